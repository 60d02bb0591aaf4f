//! The batch manifest (TOML): materials, the channels to fit, and fit
//! settings, with defaults that every material shares.
//!
//! ```toml
//! [defaults]              # optional; every key of a material may appear here
//! param = "back"
//! dt = [0.5, 1.0]         # a list makes one job per value
//! retro-half = true
//! time-limit = 600
//!
//! [[material]]
//! name = "yellow"
//! data = "data/retro-3M-jaune.dat"   # relative to the manifest's folder
//!
//! [[material]]
//! name = "gray-merl"
//! data = "merl/gray.binary"
//! channels = ["r", "g"]   # names or 0-based indices; default: every channel
//! dt = 0.1
//! relative = true
//! ```
//!
//! A material's keys override the defaults key by key. `param` and `dt` take
//! a value or a list; a material expands into one job per channel, per
//! `param` and per `dt` (in that nesting order). The keys and their defaults
//! are those of `ratbrdf fit` (see [`JobOptions`]).

use crate::error::{Error, Result};
use crate::fit::{FitSettings, Objective, Pruning, SearchMode, TermPair, ToleranceKind};
use ratbrdf_eval::{Basis, Parametrization, Prefactor};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Largest number of materials a manifest may list: a bound on the work a
/// hostile manifest can ask for before anything runs (MERL has 100, UTIA 150).
pub const MAX_MATERIALS: usize = 100_000;

/// Largest number of values in one `param` or `dt` list.
pub const MAX_LIST: usize = 64;

/// Largest number of entries in a `channels` list (a spectral file may have
/// a few hundred channels).
pub const MAX_CHANNELS: usize = 4096;

/// A value or a list of values (`dt = 0.5` or `dt = [0.5, 1.0]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum OneOrMany<T> {
    /// One value.
    One(T),
    /// Several values, one job each.
    Many(Vec<T>),
}

impl<T: Clone> OneOrMany<T> {
    /// The values as a list.
    pub fn to_vec(&self) -> Vec<T> {
        match self {
            OneOrMany::One(v) => vec![v.clone()],
            OneOrMany::Many(v) => v.clone(),
        }
    }
}

/// A channel chosen by name (`"r"`) or 0-based index (`1`).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ChannelPick {
    /// 0-based channel index.
    Index(usize),
    /// Channel name (`r`, `g`, `b` for three channels, else the index as text).
    Name(String),
}

/// How the terms are chosen (`ratbrdf fit --terms`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum TermsChoice {
    /// Total degree. Default.
    #[default]
    Given,
    /// Search the families of [`TermPair::auto_candidates`].
    Auto,
}

/// The keys of `[defaults]` and of each `[[material]]`. Every field is
/// optional; an absent one takes the default's value, and when that is
/// absent too, the default of `ratbrdf fit` given per field.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, rename_all = "kebab-case")]
pub struct JobOptions {
    /// Material name (materials only; unique, used in tables and packs).
    pub name: Option<String>,
    /// Data file, relative to the manifest's folder (materials only): ALTA
    /// text or binary, CSV, `.rbdata` or MERL `.binary`.
    pub data: Option<PathBuf>,
    /// Input parametrization of an ALTA file without `#PARAM_IN`
    /// (`ratbrdf fit --input-param`). Default: the file's.
    pub input_param: Option<String>,
    /// Channels to fit, by name or index. Default: all.
    pub channels: Option<Vec<ChannelPick>>,
    /// Fitting parametrization(s). Default: `back` (`raw` for raw data).
    pub param: Option<OneOrMany<Parametrization>>,
    /// Tolerance(s). Default: 0.5.
    pub dt: Option<OneOrMany<f64>>,
    /// Relative tolerance. Default: false.
    pub relative: Option<bool>,
    /// Cap on a segment's half width. Default: none.
    pub dt_max: Option<f64>,
    /// Clamp segment lower ends at 0 and prove `f >= 0`. Default: true.
    pub positive: Option<bool>,
    /// Keep only the retroreflection half. Default: false.
    pub retro_half: Option<bool>,
    /// Polynomial basis. Default: chebyshev.
    pub basis: Option<Basis>,
    /// Cosine prefactor. Default: cos-l-cos-v (none for raw data).
    pub prefactor: Option<Prefactor>,
    /// Omit cross terms. Default: false.
    pub separable: Option<bool>,
    /// Term choice. Default: given (total degree).
    pub terms: Option<TermsChoice>,
    /// Pruning after the search. Default: off.
    pub prune: Option<Pruning>,
    /// QP objective. Default: l2.
    pub objective: Option<Objective>,
    /// Smallest coefficient count tried. Default: 2.
    pub min_coeffs: Option<usize>,
    /// Largest coefficient count tried. Default: 100.
    pub max_coeffs: Option<usize>,
    /// Time limit of one job's search, seconds (0 = none). Default: 0.
    pub time_limit: Option<f64>,
}

macro_rules! overlay {
    ($base:expr, $over:expr, $($f:ident),*) => {
        JobOptions { $($f: $over.$f.clone().or_else(|| $base.$f.clone()),)* }
    };
}

impl JobOptions {
    /// `self` with every absent key taken from `defaults`.
    pub fn over(&self, defaults: &JobOptions) -> JobOptions {
        overlay!(
            defaults,
            self,
            name,
            data,
            input_param,
            channels,
            param,
            dt,
            relative,
            dt_max,
            positive,
            retro_half,
            basis,
            prefactor,
            separable,
            terms,
            prune,
            objective,
            min_coeffs,
            max_coeffs,
            time_limit
        )
    }

    /// The fit settings of one job: parametrization `param` (the data's own
    /// for raw data), tolerance `dt`, everything else from these options.
    /// `threads` is 0 (all cores); the batch runner sets its own.
    pub fn settings(&self, param: Parametrization, dt: f64) -> FitSettings {
        let mut s = FitSettings {
            parametrization: param,
            basis: self.basis.unwrap_or_default(),
            prefactor: self.prefactor.unwrap_or(if param.is_raw() { Prefactor::None } else { Prefactor::CosLCosV }),
            separable: self.separable.unwrap_or(false),
            prune: self.prune.unwrap_or_default(),
            mode: SearchMode::MinCoeffs,
            ..FitSettings::default()
        };
        if let Some(n) = self.min_coeffs {
            s.min_coeffs = n;
        }
        if let Some(n) = self.max_coeffs {
            s.max_coeffs = n;
        }
        if let Some(t) = self.time_limit {
            s.time_limit = t;
        }
        if let Some(o) = self.objective {
            s.qp.objective = o;
        }
        s.tolerance.dt = dt;
        s.tolerance.kind =
            if self.relative.unwrap_or(false) { ToleranceKind::Relative } else { ToleranceKind::Absolute };
        s.tolerance.dt_max = self.dt_max;
        s.tolerance.positive = self.positive.unwrap_or(true);
        s.selection.retro_half = self.retro_half.unwrap_or(false);
        if self.terms == Some(TermsChoice::Auto) {
            s.term_search = TermPair::auto_candidates(param.dim());
        }
        s
    }
}

/// A parsed manifest.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BatchManifest {
    /// Keys shared by every material.
    #[serde(default)]
    pub defaults: JobOptions,
    /// The materials, in manifest order.
    #[serde(rename = "material", default)]
    pub materials: Vec<JobOptions>,
}

/// 1-based line of byte offset `at` in `text`.
fn line_of(text: &str, at: usize) -> usize {
    text[..at.min(text.len())].matches('\n').count() + 1
}

/// Line of the `k`-th (0-based) of `count` materials: its `[[material]]`
/// header (spaces inside the brackets allowed) when every material has
/// one, else the first line that gives `name` its value (inline tables),
/// else 0.
fn material_line(text: &str, k: usize, count: usize, name: Option<&str>) -> usize {
    let headers: Vec<usize> = text
        .lines()
        .enumerate()
        .filter(|(_, l)| l.split_whitespace().collect::<String>().starts_with("[[material]]"))
        .map(|(i, _)| i + 1)
        .collect();
    if headers.len() == count {
        return headers[k];
    }
    let Some(name) = name else { return 0 };
    let quoted = [format!("\"{name}\""), format!("'{name}'")];
    text.lines().position(|l| l.contains("name") && quoted.iter().any(|q| l.contains(q.as_str()))).map_or(0, |i| i + 1)
}

/// Parses a manifest; errors name the file and the line.
pub fn parse_manifest(text: &str, path: &Path) -> Result<BatchManifest> {
    let m: BatchManifest = toml::from_str(text).map_err(|e| Error::Parse {
        path: path.into(),
        line: e.span().map(|s| line_of(text, s.start)).unwrap_or(0),
        msg: e.message().trim().to_string(),
    })?;
    let count = m.materials.len();
    let at = |k: usize, msg: String| Error::Parse {
        path: path.into(),
        line: material_line(text, k, count, m.materials[k].name.as_deref()),
        msg,
    };
    if m.materials.is_empty() {
        return Err(Error::Data { path: path.into(), msg: "no [[material]] entry".into() });
    }
    if m.materials.len() > MAX_MATERIALS {
        return Err(Error::Data { path: path.into(), msg: format!("more than {MAX_MATERIALS} materials") });
    }
    if m.defaults.name.is_some() || m.defaults.data.is_some() {
        let line = text.lines().position(|l| l.trim_start().starts_with("[defaults]")).map_or(0, |i| i + 1);
        return Err(Error::Parse { path: path.into(), line, msg: "[defaults] takes no name or data".into() });
    }
    for (k, mat) in m.materials.iter().enumerate() {
        let o = mat.over(&m.defaults);
        let name = match &o.name {
            None => return Err(at(k, format!("material {} has no name", k + 1))),
            Some(n) if n.trim().is_empty() || n.chars().any(|c| c.is_control()) => {
                return Err(at(k, format!("material {} has an empty or unprintable name", k + 1)))
            }
            Some(n) => n,
        };
        if m.materials[..k].iter().any(|p| p.name.as_ref() == Some(name)) {
            return Err(at(k, format!("material name '{name}' appears twice")));
        }
        if o.data.is_none() {
            return Err(at(k, format!("material '{name}' has no data file")));
        }
        let (params, dts) = (o.param.map(|p| p.to_vec()), o.dt.map(|d| d.to_vec()));
        for (what, n) in [("param", params.as_ref().map(Vec::len)), ("dt", dts.as_ref().map(Vec::len))] {
            match n {
                Some(0) => return Err(at(k, format!("material '{name}': {what} is an empty list"))),
                Some(n) if n > MAX_LIST => {
                    return Err(at(k, format!("material '{name}': {what} lists {n} values, at most {MAX_LIST}")))
                }
                _ => {}
            }
        }
        for dt in dts.unwrap_or_default() {
            if !(dt.is_finite() && dt > 0.0) {
                return Err(at(k, format!("material '{name}': dt must be a positive number, got {dt}")));
            }
        }
        if let Some(ch) = &o.channels {
            if ch.is_empty() {
                return Err(at(k, format!("material '{name}': channels is an empty list")));
            }
            if ch.len() > MAX_CHANNELS {
                return Err(at(k, format!("material '{name}': channels lists {}, at most {MAX_CHANNELS}", ch.len())));
            }
        }
    }
    Ok(m)
}

/// Reads and parses a manifest file.
pub fn read_manifest(path: &Path) -> Result<BatchManifest> {
    parse_manifest(&crate::io::read_text(path)?, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = r#"
[defaults]
dt = [0.5, 1.0]
retro-half = true

[[material]]
name = "a"
data = "a.dat"

[[material]]
name = "b"
data = "b.binary"
channels = ["r", 2]
dt = 0.1
relative = true
param = ["back", "light-view"]
"#;

    #[test]
    fn materials_take_the_defaults_key_by_key() {
        let m = parse_manifest(TEXT, Path::new("m.toml")).unwrap();
        let a = m.materials[0].over(&m.defaults);
        assert_eq!(a.dt.clone().unwrap().to_vec(), vec![0.5, 1.0]);
        assert_eq!(a.retro_half, Some(true));
        let b = m.materials[1].over(&m.defaults);
        assert_eq!(b.dt.clone().unwrap().to_vec(), vec![0.1]);
        assert_eq!(b.channels.clone().unwrap(), vec![ChannelPick::Name("r".into()), ChannelPick::Index(2)]);
        assert_eq!(b.param.clone().unwrap().to_vec(), vec![Parametrization::Back, Parametrization::LightView]);
        let s = b.settings(Parametrization::LightView, 0.1);
        assert_eq!(s.tolerance.kind, ToleranceKind::Relative);
        assert!(s.selection.retro_half);
        assert_eq!(s.parametrization, Parametrization::LightView);
    }

    #[test]
    fn errors_name_the_line() {
        let bad = TEXT.replace("relative = true", "relativ = true");
        match parse_manifest(&bad, Path::new("m.toml")) {
            Err(Error::Parse { line, msg, .. }) => {
                assert_eq!(line, 15, "{msg}");
                assert!(msg.contains("relativ"), "{msg}");
            }
            other => panic!("{other:?}"),
        }
        let spaced = TEXT.replace("[[material]]", "[[ material ]]").replace("name = \"b\"", "name = \"a\"");
        assert!(matches!(parse_manifest(&spaced, Path::new("m")), Err(Error::Parse { line: 10, .. })));
        let inline = "material = [{ name = \"a\", data = \"a.dat\" },\n  { name = \"a\", data = \"b.dat\" }]\n";
        assert!(matches!(parse_manifest(inline, Path::new("m")), Err(Error::Parse { line: 1, .. })));
        let twice = TEXT.replace("name = \"b\"", "name = \"a\"");
        match parse_manifest(&twice, Path::new("m.toml")) {
            Err(Error::Parse { line: 10, msg, .. }) => assert!(msg.contains("twice"), "{msg}"),
            other => panic!("{other:?}"),
        }
        let no_data = TEXT.replace("data = \"a.dat\"\n", "");
        assert!(matches!(parse_manifest(&no_data, Path::new("m")), Err(Error::Parse { line: 6, .. })));
        let neg = TEXT.replace("dt = 0.1", "dt = -1.0");
        assert!(matches!(parse_manifest(&neg, Path::new("m")), Err(Error::Parse { line: 10, .. })));
        let empty = TEXT.replace("param = [\"back\", \"light-view\"]", "param = []");
        assert!(matches!(parse_manifest(&empty, Path::new("m")), Err(Error::Parse { line: 10, .. })));
        assert!(matches!(parse_manifest("[defaults]\n", Path::new("m")), Err(Error::Data { .. })));
    }
}
