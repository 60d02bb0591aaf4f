//! `ratbrdf view`: one self-contained HTML page that shows a model (and a
//! second one beside it, and measured data with their tolerance segments).
//!
//! The page holds everything inline (no network, no CDN; it opens from
//! `file://`): the style, the models as JSON model files (docs/format.md,
//! shortest round-trip decimals, so JavaScript reads the very `f64`s), the
//! samples, and two scripts: `evaluator.js`, the Rust evaluator mirrored
//! operation for operation (same IEEE operations in the same order, the
//! crate's own `atan2` polynomial), and `page.js`, which draws with plain
//! canvas 2-D calls:
//!
//! * the plane of incidence at an incidence picked with a slider (the data's
//!   own incidences are marked, any angle between works): the fitted
//!   function of each model, the measured samples and their segments, linear
//!   or logarithmic;
//! * a map of the lobe at that incidence in the first model's own planar
//!   coordinates (the back vector's `tb cos pb, tb sin pb` for `back`,
//!   the view's `tv cos dphi, tv sin dphi` for `native`, the half vector
//!   for `rusinkiewicz`, ...; `page.js` inverts the parametrization at each
//!   pixel): model, data, model minus data, and the second model minus the
//!   first;
//! * a sphere rendered in software with the same evaluator, lit by a light
//!   the user moves, or from the camera (retro);
//! * the model's facts, computed here: sizes, basis, parametrization,
//!   prefactor, channels, the fit's Linf and L2, `Q > 0` and `P >= 0` as
//!   proven now on the domain box by the branch-and-bound certificate, and
//!   the outliers a budget left out.
//!
//! The page exposes `window.ratbrdf` (`eval`, `evalCos`, `fitted`,
//! `setIncidence`, `planeCurve`, `mapInfo`, `mapPoint`, `mapSamples`,
//! `sphereDirs`, `sphereRadiance`) so that a
//! test can read what it computes (`tests/view_browser.rs`).
//!
//! Large data files are thinned for the page, deterministically, to at most
//! a cap ([`DEFAULT_SAMPLE_CAP`] unless told) of samples: every sample in the plane of
//! incidence is kept, and an evenly spaced subset of the others ([`ViewData::new`]).

use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::fit::poles::{certify, Positivity};
use crate::fit::{FitSettings, DEFAULT_CELL_BUDGET};
use ratbrdf_eval::format::ModelFileV1;
use ratbrdf_eval::{Model, Parametrization};
use serde_json::{json, Value};

/// Default cap on the samples a page carries (about 1.3 MB of numbers for
/// one channel): enough for every sample of the bundled files' retro halves
/// but the dense ones, which are thinned.
pub const DEFAULT_SAMPLE_CAP: usize = 20_000;

/// A sample counts as in the plane of incidence when its native third
/// coordinate `tv sin dphi` is within this of 0 (radians): the data files
/// write `1e-16` there.
pub const IN_PLANE: f64 = 1e-6;

const STYLE: &str = include_str!("page.css");
const EVALUATOR: &str = include_str!("evaluator.js");
const SCRIPT: &str = include_str!("page.js");

/// One model shown on the page.
pub struct ViewModel<'a> {
    /// Label on the page (the file name).
    pub label: String,
    /// The model, as loaded (`Model::check` passed).
    pub model: &'a Model,
}

/// Measured samples prepared for the page: selected as `ratbrdf eval`
/// selects them, with the same segments, in native coordinates, thinned to
/// the cap.
#[derive(Clone, Debug)]
pub struct ViewData {
    /// The data file, as given.
    pub source: String,
    /// Samples in the file.
    pub total: usize,
    /// Samples the selection kept (`--retro-half`).
    pub selected: usize,
    /// The samples on the page, in native coordinates (`tl, tv cos dphi, tv sin dphi`).
    pub native: Dataset,
    /// Per channel, the segments `(lo, hi)` of the samples on the page;
    /// `None` when the model records no tolerance and none was given.
    pub segments: Option<Vec<(Vec<f64>, Vec<f64>)>>,
    /// What the segments are, or why there are none, in words.
    pub tolerance: String,
    /// Per channel, which samples on the page the model lists as outliers.
    pub outliers: Vec<Vec<bool>>,
    /// How the samples were thinned, in words (`None` if all are shown).
    pub thinned: Option<String>,
}

impl ViewData {
    /// The page's samples of `data` (already on `model`'s channels): the
    /// selection of `settings` (`ratbrdf::fit::select`), the segments of
    /// `settings` when `tolerance` is `Some` (its text says what they are),
    /// the model's outliers, then at most `cap` samples: all those in the
    /// plane of incidence (up to `cap`), then an evenly spaced subset of the
    /// others in file order.
    pub fn new(
        data: &Dataset,
        model: &Model,
        settings: &FitSettings,
        tolerance: std::result::Result<String, String>,
        cap: usize,
    ) -> Result<ViewData> {
        data.require_directions("a page of plots in the plane of incidence")?;
        let sel = crate::fit::select(data, settings)?;
        let segs: Option<Vec<_>> = tolerance.is_ok().then(|| {
            (0..sel.data.nout).map(|c| crate::fit::segments(&sel.data, c, settings, settings.tolerance.dt)).collect()
        });
        let (masks, _, _) = crate::fit::outlier_masks(model, &sel.data);
        let native_all = data.to_param(Parametrization::Native);
        let in_plane = |i: usize| native_all.xi(sel.original[i])[2].abs() <= IN_PLANE;
        let n = sel.data.len();
        let cap = cap.max(1);
        let mut keep: Vec<bool> = vec![n <= cap; n];
        let mut thinned = None;
        if n > cap {
            let plane: Vec<usize> = (0..n).filter(|&i| in_plane(i)).take(cap).collect();
            for &i in &plane {
                keep[i] = true;
            }
            let others: Vec<usize> = (0..n).filter(|&i| !keep[i] && !in_plane(i)).collect();
            // An evenly spaced subset of the others, in file order: the k-th
            // of `room` is others[floor(k * len / room)].
            let room = (cap - plane.len()).min(others.len());
            for k in 0..room {
                keep[others[k * others.len() / room]] = true;
            }
            thinned = Some(format!(
                "{} of the {n} selected samples shown (cap {cap}): all {} in the plane of incidence, and {room} of the \
                 {} others, evenly spaced in file order",
                plane.len() + room,
                plane.len(),
                others.len()
            ));
        }
        let kept: Vec<usize> = (0..n).filter(|&i| keep[i]).collect();
        let orig: std::collections::HashSet<usize> = kept.iter().map(|&i| sel.original[i]).collect();
        let native = native_all.filter(|i| orig.contains(&i));
        let pick = |v: &[f64]| kept.iter().map(|&i| v[i]).collect::<Vec<f64>>();
        Ok(ViewData {
            source: data.source.display().to_string(),
            total: data.len(),
            selected: n,
            native,
            segments: segs.map(|s| s.iter().map(|(lo, hi)| (pick(lo), pick(hi))).collect()),
            tolerance: match tolerance {
                Ok(t) | Err(t) => t,
            },
            outliers: masks.iter().map(|m| kept.iter().map(|&i| m[i]).collect()).collect(),
            thinned,
        })
    }
}

/// What the segments of a page are, from the settings `eval` uses
/// ([`crate::output::models::recorded_settings`], with `dt` the tolerance
/// given on the command line, if any), or why there are none (`Err`).
pub fn tolerance_text(model: &Model, dt: Option<f64>, s: &FitSettings) -> std::result::Result<String, String> {
    let kind = match s.tolerance.kind {
        crate::fit::ToleranceKind::Relative => "relative",
        _ => "absolute",
    };
    if let Some(dt) = dt {
        return Ok(format!("{kind} {dt} (--dt)"));
    }
    match model.meta.iter().find(|(k, _)| k == "tolerance").map(|(_, v)| v.as_str()) {
        None => Err("the model records no tolerance (meta `tolerance`): no segments drawn; give --dt".into()),
        Some(t) if t.starts_with("none") => {
            Err("the model was fitted without a tolerance (the most accurate of its size): no segments".into())
        }
        Some(_) if s.tolerance.use_file_intervals => {
            Ok("the data file's own intervals, as the model was fitted".into())
        }
        Some(t) => Ok(format!("the model's tolerance, {t}")),
    }
}

/// What the page is made with.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct PageOptions {
    /// The channel selected when the page opens (an index of the first model).
    pub channel: usize,
}

/// A generated page.
#[derive(Clone, Debug)]
pub struct Page {
    /// The HTML document.
    pub html: String,
    /// Proof results per model and channel: `(Q > 0 proven, P >= 0 proven)`.
    pub proofs: Vec<Vec<(bool, bool)>>,
}

/// A number as the page stores a sample: 7 significant digits (shortest
/// form), enough for any plot; non-finite values as `null`.
fn short(v: f64) -> Value {
    if !v.is_finite() {
        return Value::Null;
    }
    let s = format!("{v:.6e}");
    serde_json::from_str::<Value>(&s).unwrap_or(Value::Null)
}

fn shorts(v: impl IntoIterator<Item = f64>) -> Value {
    Value::Array(v.into_iter().map(short).collect())
}

/// `proven (N cells)` or why not, for the facts table.
fn proof_text(p: &Positivity) -> String {
    match p {
        Positivity::Proven { cells } => format!("proven ({cells} cells)"),
        Positivity::Witness { q_rel, .. } => format!("NOT proven: a point of ratio {q_rel:.3e}"),
        Positivity::Unresolved { cells, q_rel, .. } => {
            format!("NOT proven: undecided after {cells} cells (lowest ratio {q_rel:.3e})")
        }
    }
}

/// The facts of one model, as `[label, value]` rows, and the proofs.
fn facts(v: &ViewModel) -> (Value, Vec<(bool, bool)>) {
    let m = v.model;
    let meta = |k: &str| m.meta.iter().find(|(kk, _)| kk == k).map(|(_, v)| v.as_str());
    let dim = m.dim();
    let mut rows: Vec<(String, String)> = vec![
        ("file".into(), v.label.clone()),
        (
            "parametrization".into(),
            format!("{} ({})", m.parametrization.cli_name(), m.parametrization.coord_names().join(", ")),
        ),
        ("basis".into(), m.basis.name().into()),
        ("prefactor".into(), m.prefactor.name().into()),
        (
            "fitted values".into(),
            match m.output {
                ratbrdf_eval::OutputUnit::InvSteradian => "f_r (1/sr)".into(),
                ratbrdf_eval::OutputUnit::InvSteradianCosineFactor => "f_r cos(theta_v) (cosine-weighted)".into(),
            },
        ),
        ("channels".into(), m.channels.iter().map(|c| c.name.as_str()).collect::<Vec<_>>().join(", ")),
        ("tolerance of the fit".into(), meta("tolerance").unwrap_or("not recorded").into()),
    ];
    let mut proofs = vec![];
    for ch in &m.channels {
        let q = certify(m.basis, &ch.q, dim, DEFAULT_CELL_BUDGET);
        let p = certify(m.basis, &ch.p, dim, DEFAULT_CELL_BUDGET);
        proofs.push((q.is_proven(), p.is_proven()));
        let s = &ch.stats;
        rows.push((
            format!("channel {}", ch.name),
            format!(
                "N = {} (np {}, nq {}); Linf {:.4e}, L2 {:.4e} over {} samples (as fitted); Q > 0 on the box: {}; \
                 P >= 0 (f >= 0): {}",
                ch.coeff_count(),
                ch.p.coeffs.len(),
                ch.q.coeffs.len(),
                s.linf,
                s.l2,
                s.samples,
                proof_text(&q),
                proof_text(&p)
            ),
        ));
    }
    let outliers = m.meta.iter().filter(|(k, _)| k == "outlier").count();
    rows.push((
        "outliers".into(),
        match meta("outlier_budget") {
            Some(b) => format!("{outliers} samples left outside (budget {b} per channel)"),
            None => "none (no outlier budget)".into(),
        },
    ));
    if let Some(src) = meta("source") {
        rows.push(("fitted from".into(), src.into()));
    }
    let rows = Value::Array(rows.into_iter().map(|(a, b)| json!([a, b])).collect());
    (rows, proofs)
}

/// The data block of the page.
fn data_json(d: &ViewData, nout: usize) -> Value {
    let x = |j: usize| shorts((0..d.native.len()).map(|i| d.native.xi(i)[j]));
    let y: Vec<Value> = (0..nout).map(|c| shorts((0..d.native.len()).map(|i| d.native.yi(i, c)))).collect();
    let (lo, hi): (Vec<Value>, Vec<Value>) = match &d.segments {
        Some(s) => s.iter().map(|(lo, hi)| (shorts(lo.iter().copied()), shorts(hi.iter().copied()))).unzip(),
        None => (vec![], vec![]),
    };
    let outliers: Vec<Value> = d
        .outliers
        .iter()
        .map(|m| Value::Array(m.iter().enumerate().filter(|(_, &o)| o).map(|(i, _)| json!(i)).collect()))
        .collect();
    json!({
        "source": d.source,
        "total": d.total,
        "selected": d.selected,
        "shown": d.native.len(),
        "thinned": d.thinned,
        "tolerance": d.tolerance,
        "segments": d.segments.is_some(),
        "tl": x(0), "x1": x(1), "x2": x(2),
        "y": y, "lo": lo, "hi": hi,
        "outliers": outliers,
        "channels": (0..nout).map(|c| d.native.channel_name(c)).collect::<Vec<_>>(),
    })
}

/// Writes `s` so that it cannot close the `<script>` element it sits in.
fn script_safe(s: &str) -> String {
    s.replace("</", "<\\/")
}

/// The page for `models` (one or two) and optional `data` (on the first
/// model's channels). Refuses raw-coordinate models (no directions to
/// draw) and more than two models.
pub fn build_page(models: &[ViewModel], data: Option<&ViewData>, opts: &PageOptions) -> Result<Page> {
    if models.is_empty() || models.len() > 2 {
        return Err(Error::Settings(format!("a page shows one or two models, not {}", models.len())));
    }
    let mut mj = vec![];
    let mut proofs = vec![];
    for v in models {
        let m = v.model;
        m.check().map_err(|e| Error::Settings(format!("{}: inconsistent model: {e}", v.label)))?;
        if m.parametrization.is_raw() {
            return Err(Error::Settings(format!(
                "{}: a model of raw coordinates has no directions to draw in a plane of incidence",
                v.label
            )));
        }
        let (rows, p) = facts(v);
        proofs.push(p);
        mj.push(json!({ "label": v.label, "file": ModelFileV1::from(m), "facts": rows }));
    }
    let nout = models[0].model.channels.len();
    if let Some(d) = data {
        if d.native.nout != nout {
            return Err(Error::Settings(format!(
                "{} has {} channels but the model has {nout}",
                d.source, d.native.nout
            )));
        }
    }
    let channel = opts.channel.min(nout - 1);
    let payload = json!({
        "generator": format!("ratbrdf {}", env!("CARGO_PKG_VERSION")),
        "models": mj,
        "data": data.map(|d| data_json(d, nout)),
        "channel": channel,
        "inPlane": IN_PLANE,
    });
    let title = models.iter().map(|v| v.label.as_str()).collect::<Vec<_>>().join(" vs ");
    let html = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>ratbrdf view: {title}</title>\n\
         <style>\n{STYLE}</style>\n</head>\n<body>\n{BODY}\n<script type=\"application/json\" id=\"ratbrdf-data\">{data}</script>\n\
         <script>\n{eval}</script>\n<script>\n{page}</script>\n</body>\n</html>\n",
        title = html_escape(&title),
        BODY = include_str!("body.html"),
        data = script_safe(&payload.to_string()),
        eval = script_safe(EVALUATOR),
        page = script_safe(SCRIPT),
    );
    Ok(Page { html, proofs })
}

/// `&`, `<`, `>`, `"` escaped for HTML text.
fn html_escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_numbers_and_safe_scripts() {
        assert_eq!(short(0.261_799_387_799_149_4).to_string(), "0.2617994");
        assert_eq!(short(f64::NAN), Value::Null);
        assert_eq!(script_safe("a</script>b"), "a<\\/script>b");
        assert_eq!(html_escape("<a&b>"), "&lt;a&amp;b&gt;");
    }
}
