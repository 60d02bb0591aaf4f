//! What several verbs share: reading data with an optional input
//! parametrization, printing a verification.

use ratbrdf::data::Dataset;
use ratbrdf::fit::Verification;
use ratbrdf::output::models;
use ratbrdf::{FitSettings, ToleranceKind};
use std::path::Path;

pub fn load_data(path: &Path, input_param: Option<&str>) -> Result<Dataset, ratbrdf::Error> {
    let p = input_param.map(ratbrdf::data::input_param_by_name).transpose()?;
    // ALTA text, CSV, .rbdata or MERL, by extension (see docs/format.md).
    ratbrdf::data::read_data_with(path, p)
}

/// Prints a verification; `names` label the channels (e.g. r, g, b).
pub fn print_verification(v: &Verification, names: &[String]) {
    out!(
        "verification: {} samples, {} outside their segments, min Q/sum|b| on the domain grid {:.3e}, Q > 0 on the box: {}, P >= 0 (f >= 0) on the box: {}",
        v.samples,
        v.outside,
        v.q_min_rel,
        if v.positivity.iter().all(|p| p.is_proven()) { "proven" } else { "NOT proven" },
        if v.nonnegativity.iter().all(|p| p.is_proven()) { "proven" } else { "NOT proven" },
    );
    if v.excluded > 0 {
        out!("  {} samples excluded as the model's outliers (not checked, not in Linf and L2)", v.excluded);
    }
    for (c, (linf, l2)) in v.linf.iter().zip(&v.l2).enumerate() {
        let name = names.get(c).map_or_else(|| c.to_string(), |n| n.clone());
        out!("  channel {name}: Linf {linf:.4e}, L2 {l2:.4e}");
    }
}

/// The model of `path`, or with `material` that material of the pack at
/// `path`.
pub fn load_model(path: &Path, material: Option<&str>) -> Result<ratbrdf::Model, ratbrdf::Error> {
    let mut head = [0u8; 8];
    let is_pack = std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut head))
        .is_ok_and(|_| &head == ratbrdf::eval::pack::MAGIC);
    match (is_pack, material) {
        (false, None) => models::load(path),
        (false, Some(_)) => Err(ratbrdf::Error::Settings(format!(
            "--material picks a material of a pack, and {} is not a pack (.rbpack)",
            path.display()
        ))),
        (true, m) => {
            let pack = ratbrdf::output::scene::load_pack(path)?;
            let names = pack.names().collect::<Vec<_>>().join(", ");
            let m = m.ok_or_else(|| {
                ratbrdf::Error::Settings(format!(
                    "{} is a pack: name the material with --material ({names})",
                    path.display()
                ))
            })?;
            pack.get(m).cloned().ok_or_else(|| {
                ratbrdf::Error::Settings(format!("{} has no material '{m}' (it has: {names})", path.display()))
            })
        }
    }
}

/// `data` on the channels of `model`: all of them when the counts agree,
/// else the data's channels of the model's channel names (a pack keeps the
/// channels a scene uses, under their names).
pub fn on_model_channels(data: Dataset, model: &ratbrdf::Model, path: &Path) -> Result<Dataset, ratbrdf::Error> {
    if data.nout == model.channels.len() {
        return Ok(data);
    }
    let names: Vec<String> = (0..data.nout).map(|c| data.channel_name(c)).collect();
    let picked: Option<Vec<usize>> = model.channels.iter().map(|ch| names.iter().position(|n| *n == ch.name)).collect();
    match picked {
        Some(list) => Ok(data.channels(&list)),
        None => Err(ratbrdf::Error::Settings(format!(
            "{} has {} channels ({}) but the model has {} ({}): no data channel of each model channel's name",
            path.display(),
            data.nout,
            names.join(", "),
            model.channels.len(),
            model.channels.iter().map(|c| c.name.as_str()).collect::<Vec<_>>().join(", ")
        ))),
    }
}

/// The settings `eval` checks `model` with: its parametrization, the
/// retro-half selection, and the tolerance given (`dt`, `relative`) or else
/// the model's own, rebuilt from its `meta` keys (docs/format.md). `view`
/// draws the same segments.
pub fn settings_for_model(
    model: &ratbrdf::Model,
    dt: Option<f64>,
    relative: bool,
    retro_half: bool,
) -> Result<FitSettings, ratbrdf::Error> {
    let mut s = FitSettings { parametrization: model.parametrization, ..FitSettings::default() };
    s.selection.retro_half = retro_half;
    let meta = |k: &str| model.meta.iter().find(|(kk, _)| kk == k).map(|(_, v)| v.clone());
    // Tolerance: explicit (the file's intervals are then not used), else the
    // model's own, as `fit` recorded it (docs/format.md, `meta` keys).
    s.tolerance.use_file_intervals = false;
    match dt {
        Some(dt) => {
            s.tolerance.dt = dt;
            s.tolerance.kind = if relative { ToleranceKind::Relative } else { ToleranceKind::Absolute };
        }
        None => {
            s.tolerance.dt_max = meta("dt_max").and_then(|v| v.parse().ok());
            s.tolerance.positive = meta("positive").as_deref() != Some("false");
            s.tolerance.use_file_intervals = meta("file_intervals").as_deref() == Some("true");
            // Noise-aware segments: "neighbours factor" (docs/format.md, `meta`).
            s.tolerance.noise = meta("noise").and_then(|v| {
                let mut it = v.split_whitespace();
                let neighbours = it.next()?.parse().ok()?;
                let factor = it.next()?.parse().ok()?;
                Some(ratbrdf::NoiseWidth { neighbours, factor })
            });
            if let Some(t) = meta("tolerance") {
                let mut it = t.split_whitespace();
                let kind = it.next();
                if kind == Some("none") {
                    // A most accurate model of its size, fitted without a
                    // tolerance: no sample can be outside.
                    s.tolerance.dt = f64::INFINITY;
                }
                if kind == Some("relative") {
                    s.tolerance.kind = ToleranceKind::Relative;
                }
                if let Some(dt) = it.next().and_then(|v| v.parse().ok()) {
                    s.tolerance.dt = dt;
                }
            }
        }
    }
    // Infinite only from a model fitted without a tolerance (`--dt` takes numbers).
    if s.tolerance.dt.is_nan() || s.tolerance.dt <= 0.0 || (dt.is_some() && !s.tolerance.dt.is_finite()) {
        return Err(ratbrdf::Error::Settings(format!("--dt must be a finite number > 0, got {}", s.tolerance.dt)));
    }
    Ok(s)
}
