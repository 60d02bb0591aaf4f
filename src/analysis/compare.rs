//! The model comparison of the paper's Table 1: every parametric model in
//! both retro cosines and the rational function in both parametrizations,
//! on the same samples, by L2 (RMS) and Linf.
//!
//! # Models
//! [`models`] lists, all with the diffuse term `kd`:
//! * Lafortune (one retroreflective lobe; no retro cosine, no Fresnel or
//!   shadowing: the paper notes the lobe reproduces both);
//! * Blinn, Beckmann and ABC in the back (`cosB`) and light-view (`cosR`)
//!   cosines, each with the retro Fresnel term and Smith shadowing unless
//!   switched off ([`CompareSettings::fresnel`], [`CompareSettings::shadowing`]).
//!   With both on, the models without them are special cases (`F0 -> 1`,
//!   `alpha_g -> 0`), so the fit can only be better on the same data.
//!
//! Each is fitted by [`super::nlfit::fit_samples`] on the samples of
//! [`crate::fit::select`] with [`CompareSettings::fit`]'s selection.
//!
//! # Rational fits
//! [`crate::fit()`] with [`CompareSettings::fit`] (default settings except
//! what the caller changed: retro half, `dt`, `max_coeffs`, `time_limit`),
//! once with [`Parametrization::Back`] and once with
//! [`Parametrization::LightView`]. L2 and Linf are those of the post-fit
//! verification, on the same samples as the parametric models. Without a
//! verified model the row carries the channel status instead.
//!
//! # The paper's values
//! [`paper_table1`] returns the published Table 1 column of a material
//! (method notes, section 9) recognised from the data file name: "jaune"
//! or "yellow", "gray" or "grey", "orange". The paper computed them on the
//! densified data, retro half.

use super::nlfit::{fit_samples, samples, NlFitReport, NlFitSettings};
use super::parametric::{Lobe, ParametricModel, RetroCosine};
use crate::data::Dataset;
use crate::error::Result;
use crate::fit::FitSettings;
use crate::fit::{ChannelStatus, Progress};
use ratbrdf_eval::Parametrization;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::time::Instant;

/// Settings of a comparison, with documented defaults.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CompareSettings {
    /// Selection and rational-fit settings; its `parametrization` is
    /// ignored (both are fitted). Default: [`FitSettings::default`].
    pub fit: FitSettings,
    /// Nonlinear fit settings (also chooses the channel). Default: [`NlFitSettings::default`].
    pub nl: NlFitSettings,
    /// Retro Fresnel term on Blinn, Beckmann and ABC. Default: true.
    pub fresnel: bool,
    /// Smith shadowing on Blinn, Beckmann and ABC. Default: true.
    pub shadowing: bool,
    /// Run the rational fits. Default: true.
    pub rational: bool,
}

impl Default for CompareSettings {
    fn default() -> Self {
        CompareSettings {
            fit: FitSettings::default(),
            nl: NlFitSettings::default(),
            fresnel: true,
            shadowing: true,
            rational: true,
        }
    }
}

/// The parametric models compared (module docs), Lafortune first.
pub fn models(s: &CompareSettings) -> Vec<ParametricModel> {
    let mut v =
        vec![ParametricModel { lobe: Lobe::Lafortune { lobes: 1 }, fresnel: false, shadowing: false, diffuse: true }];
    for make in [Lobe::Blinn as fn(RetroCosine) -> Lobe, Lobe::Beckmann, Lobe::Abc] {
        for c in RetroCosine::ALL {
            v.push(ParametricModel { lobe: make(c), fresnel: s.fresnel, shadowing: s.shadowing, diffuse: true });
        }
    }
    v
}

/// Outcome of one rational fit.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RationalResult {
    /// Fitting parametrization.
    pub parametrization: Parametrization,
    /// Channel status of the search.
    pub status: ChannelStatus,
    /// True when a model was found and passed the post-fit verification.
    pub verified: bool,
    /// Coefficient count `np + nq` of the best split found (verified or not).
    pub coeffs: Option<usize>,
    /// Numerator size.
    pub np: Option<usize>,
    /// Denominator size.
    pub nq: Option<usize>,
    /// RMS error (verification, else the best split's own).
    pub l2: Option<f64>,
    /// Largest absolute error.
    pub linf: Option<f64>,
    /// Largest size tried.
    pub largest_size_tried: Option<usize>,
    /// Wall time in seconds.
    pub seconds: f64,
}

impl RationalResult {
    /// Short status text: `"verified"`, `"unverified"` (a best split whose
    /// model failed the post-fit verification), or the channel status and
    /// the largest size tried, e.g. `"no-fit (up to N = 100)"`.
    pub fn status_text(&self) -> String {
        match (self.verified, self.coeffs) {
            (true, Some(_)) => "verified".into(),
            (false, Some(_)) => "unverified".into(),
            _ => {
                let s = serde_json::to_value(self.status).ok().and_then(|v| v.as_str().map(String::from));
                let s = s.unwrap_or_else(|| format!("{:?}", self.status));
                match self.largest_size_tried {
                    Some(n) => format!("{s} (up to N = {n})"),
                    None => s,
                }
            }
        }
    }
}

/// One fitted model of the comparison.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Fitted {
    /// A parametric model.
    Parametric(NlFitReport),
    /// A rational fit.
    Rational(RationalResult),
}

/// A row of the comparison: one model family, up to two variants.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CompareRow {
    /// Family: `"Lafortune"`, `"Blinn"`, `"Beckmann"`, `"ABC"`, `"Rational"`.
    pub family: String,
    /// Name with its factors, without the cosine, e.g. `"ABC + Fresnel + Smith + kd"`.
    pub label: String,
    /// Back variant (or the only one, for Lafortune).
    pub back: Option<Fitted>,
    /// Light-view variant.
    pub light_view: Option<Fitted>,
}

/// Published Table 1 column of one material (L2 on the densified data).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PaperColumn {
    /// `"yellow"`, `"gray"` or `"orange"`.
    pub material: String,
    /// Lafortune.
    pub lafortune: f64,
    /// Blinn back and light-view.
    pub blinn: [f64; 2],
    /// Beckmann back and light-view.
    pub beckmann: [f64; 2],
    /// ABC back and light-view.
    pub abc: [f64; 2],
    /// Rational back and light-view.
    pub rational: [f64; 2],
    /// Coefficients of the rational fits (max error 0.5, orange 1.0).
    pub coeffs: usize,
}

impl PaperColumn {
    /// The published value(s) of a family as text: `"0.443 (0.454)"`.
    pub fn text(&self, family: &str) -> String {
        let pair = |p: [f64; 2]| format!("{:.3} ({:.3})", p[0], p[1]);
        match family {
            "Lafortune" => format!("{:.3}", self.lafortune),
            "Blinn" => pair(self.blinn),
            "Beckmann" => pair(self.beckmann),
            "ABC" => pair(self.abc),
            "Rational" => format!("{}, {} coeffs", pair(self.rational), self.coeffs),
            _ => String::new(),
        }
    }
}

/// The paper's Table 1 column of the material named in `source` (a file
/// name or path): "jaune"/"yellow", "gray"/"grey", "orange"; `None` else.
pub fn paper_table1(source: &str) -> Option<PaperColumn> {
    let name = std::path::Path::new(source)
        .file_name()
        .map(|s| s.to_string_lossy().to_lowercase())
        .unwrap_or_else(|| source.to_lowercase());
    let col = |m: &str, l, b, be, a, r, c| PaperColumn {
        material: m.into(),
        lafortune: l,
        blinn: b,
        beckmann: be,
        abc: a,
        rational: r,
        coeffs: c,
    };
    if name.contains("jaune") || name.contains("yellow") {
        Some(col("yellow", 0.689, [1.109, 1.109], [1.505, 1.110], [0.443, 0.454], [0.092, 0.080], 48))
    } else if name.contains("gray") || name.contains("grey") {
        Some(col("gray", 0.906, [1.165, 1.165], [2.858, 2.218], [1.163, 1.177], [0.191, 0.189], 35))
    } else if name.contains("orange") {
        Some(col("orange", 0.589, [1.007, 1.007], [1.442, 1.119], [0.751, 0.780], [0.256, 0.293], 70))
    } else {
        None
    }
}

/// Result of [`compare`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CompareReport {
    /// Data source.
    pub source: String,
    /// Samples compared on (after the selection).
    pub samples: usize,
    /// Settings used.
    pub settings: CompareSettings,
    /// Lafortune, Blinn, Beckmann, ABC, then Rational (if run).
    pub rows: Vec<CompareRow>,
    /// The paper's values for this material, when recognised.
    pub paper: Option<PaperColumn>,
    /// Wall time in seconds.
    pub seconds: f64,
}

/// A number in 6 significant digits, in exponent form outside `[1e-3, 1e6)`.
fn short(v: f64) -> String {
    if v == 0.0 || (1e-3..1e6).contains(&v.abs()) {
        let digits = (5 - v.abs().log10().floor().max(0.0) as i32).max(0) as usize;
        format!("{v:.digits$}")
    } else {
        format!("{v:.5e}")
    }
}

fn errors_of(f: &Fitted) -> (Option<f64>, Option<f64>) {
    match f {
        Fitted::Parametric(r) => (Some(r.l2), Some(r.linf)),
        Fitted::Rational(r) => (r.l2, r.linf),
    }
}

fn status_of(f: &Fitted) -> String {
    match f {
        Fitted::Parametric(r) => serde_json::to_value(r.status)
            .ok()
            .and_then(|v| v.as_str().map(String::from))
            .unwrap_or_else(|| format!("{:?}", r.status)),
        Fitted::Rational(r) => r.status_text(),
    }
}

impl CompareReport {
    /// The parametric fit of smallest L2, with its variant name.
    pub fn best_parametric(&self) -> Option<&NlFitReport> {
        self.rows
            .iter()
            .flat_map(|r| [&r.back, &r.light_view])
            .filter_map(|f| match f {
                Some(Fitted::Parametric(p)) => Some(p),
                _ => None,
            })
            .min_by(|a, b| a.l2.total_cmp(&b.l2))
    }

    /// The comparison as a Markdown table (Table 1 layout: one row per
    /// model, back and light-view side by side), with the paper's column
    /// when `paper` is set and the material is recognised.
    pub fn markdown(&self, paper: bool) -> String {
        let paper = if paper { self.paper.as_ref() } else { None };
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{} samples of {}{}; L2 = RMS error, Linf = largest error, in the data's unit.\n",
            self.samples,
            self.source,
            if self.settings.fit.selection.retro_half { " (retro half)" } else { "" }
        );
        let mut head = "| model | back L2 | back Linf | light-view L2 | light-view Linf | size | status |".to_string();
        let mut rule = "|---|---|---|---|---|---|---|".to_string();
        if let Some(p) = paper {
            head += &format!(" paper L2 {}: back (light-view) |", p.material);
            rule += "---|";
        }
        let _ = writeln!(s, "{head}\n{rule}");
        let num = |x: Option<f64>| x.map(|v| format!("{v:.3}")).unwrap_or_else(|| "-".into());
        for r in &self.rows {
            let (bl2, blinf) = r.back.as_ref().map(errors_of).unwrap_or((None, None));
            let (ll2, llinf) = r.light_view.as_ref().map(errors_of).unwrap_or((None, None));
            let size = match (&r.back, &r.light_view) {
                (Some(Fitted::Parametric(p)), _) | (None, Some(Fitted::Parametric(p))) => {
                    format!("{} params", p.params.len())
                }
                (b, l) => {
                    let c = |f: &Option<Fitted>| match f {
                        Some(Fitted::Rational(x)) => x.coeffs.map(|n| n.to_string()).unwrap_or_else(|| "-".into()),
                        _ => "-".into(),
                    };
                    format!("{} / {} coeffs", c(b), c(l))
                }
            };
            let st: Vec<String> = [&r.back, &r.light_view].iter().filter_map(|f| f.as_ref().map(status_of)).collect();
            let mut line = format!(
                "| {} | {} | {} | {} | {} | {} | {} |",
                r.label,
                num(bl2),
                num(blinf),
                num(ll2),
                num(llinf),
                size,
                st.join(" / ")
            );
            if let Some(p) = paper {
                line += &format!(" {} |", p.text(&r.family));
            }
            let _ = writeln!(s, "{line}");
        }
        let _ = writeln!(s, "\nFitted parameters:\n");
        for r in &self.rows {
            for f in [&r.back, &r.light_view].into_iter().flatten() {
                if let Fitted::Parametric(p) = f {
                    let ps: Vec<String> = p
                        .param_specs
                        .iter()
                        .zip(&p.params)
                        .map(|(sp, v)| format!("{} = {}", sp.name, short(*v)))
                        .collect();
                    let _ = writeln!(s, "* {}: {}", p.name, ps.join(", "));
                }
            }
        }
        s
    }
}

fn rational(
    data: &Dataset,
    s: &CompareSettings,
    p: Parametrization,
    progress: &dyn Progress,
) -> Result<RationalResult> {
    let start = Instant::now();
    let fs = FitSettings { parametrization: p, ..s.fit.clone() };
    let rep = crate::fit(data, &fs, progress)?;
    let c = s.nl.channel.min(rep.channels.len().saturating_sub(1));
    let ch = &rep.channels[c];
    let verified = rep.model.is_some();
    let (l2, linf) = match (&rep.verification, &ch.best) {
        (Some(v), _) if verified => (v.l2.get(c).copied(), v.linf.get(c).copied()),
        (_, Some(b)) => (Some(b.l2), Some(b.linf)),
        _ => (None, None),
    };
    Ok(RationalResult {
        parametrization: p,
        status: ch.status,
        verified,
        coeffs: ch.best.as_ref().map(|b| b.np + b.nq),
        np: ch.best.as_ref().map(|b| b.np),
        nq: ch.best.as_ref().map(|b| b.nq),
        l2,
        linf,
        largest_size_tried: ch.sizes.iter().map(|z| z.n).max(),
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Runs the comparison (module docs). `progress` receives one event per
/// finished parametric fit, then the rational fits' events, each
/// parametrization announced by [`crate::fit::ProgressEvent::RationalStarted`].
///
/// `Err` for invalid settings or data (as [`crate::fit()`]); fits that do not
/// converge or find no rational function are statuses in the rows.
pub fn compare(data: &Dataset, s: &CompareSettings, progress: &dyn Progress) -> Result<CompareReport> {
    data.require_directions("comparing parametric BRDF models")?;
    let start = Instant::now();
    let smp = samples(data, &s.fit, s.nl.channel)?;
    let ms = models(s);
    let done = std::sync::atomic::AtomicUsize::new(0);
    let fits: Vec<NlFitReport> = ms
        .par_iter()
        .map(|m| {
            let r = fit_samples(&smp, m, &s.nl);
            let d = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress.event(crate::fit::ProgressEvent::ParametricDone { done: d, total: ms.len() });
            r
        })
        .collect::<Result<Vec<_>>>()?;
    let mut rows: Vec<CompareRow> = vec![];
    for (m, f) in ms.iter().zip(fits) {
        let label = m.label();
        let family = m.lobe.family().to_string();
        let idx = match rows.iter().position(|r| r.family == family) {
            Some(i) => i,
            None => {
                rows.push(CompareRow { family, label, back: None, light_view: None });
                rows.len() - 1
            }
        };
        match m.lobe.cosine() {
            Some(RetroCosine::LightView) => rows[idx].light_view = Some(Fitted::Parametric(f)),
            _ => rows[idx].back = Some(Fitted::Parametric(f)),
        }
    }
    if s.rational {
        progress.event(crate::fit::ProgressEvent::RationalStarted { param: Parametrization::Back });
        let b = rational(data, s, Parametrization::Back, progress)?;
        progress.event(crate::fit::ProgressEvent::RationalStarted { param: Parametrization::LightView });
        let l = rational(data, s, Parametrization::LightView, progress)?;
        rows.push(CompareRow {
            family: "Rational".into(),
            label: format!("Rational (dt {})", s.fit.tolerance.dt),
            back: Some(Fitted::Rational(b)),
            light_view: Some(Fitted::Rational(l)),
        });
    }
    Ok(CompareReport {
        source: data.source.display().to_string(),
        samples: smp.len(),
        settings: s.clone(),
        rows,
        paper: paper_table1(&data.source.display().to_string()),
        seconds: start.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_lookup() {
        assert_eq!(paper_table1("../shared/data/retro-3M-jaune-dense.dat").unwrap().coeffs, 48);
        assert_eq!(paper_table1("retro-gray-tape.dat").unwrap().abc, [1.163, 1.177]);
        assert_eq!(paper_table1("Orange.dat").unwrap().material, "orange");
        assert!(paper_table1("/data/grayish/other.dat").is_none(), "matched on the file name only");
        assert_eq!(paper_table1("yellow.dat").unwrap().text("ABC"), "0.443 (0.454)");
    }

    #[test]
    fn model_list() {
        let m = models(&CompareSettings::default());
        assert_eq!(m.len(), 7);
        assert_eq!(m[0].name(), "Lafortune + kd");
        assert_eq!(m[6].name(), "ABC light-view + Fresnel + Smith + kd");
    }
}
