//! `ratbrdf eval`: a model checked against a data file.

use super::shared::{load_data, print_verification};
use clap::Args;
use ratbrdf::data::Dataset;
use ratbrdf::output::models;
use ratbrdf::{FitSettings, ToleranceKind};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Args)]
pub struct EvalArgs {
    /// Model file (.json or .rbrdf), or a pack (.rbpack) with --material.
    model: PathBuf,
    /// Data file (ALTA text, CSV, .rbdata, MERL).
    data: PathBuf,
    /// Input parametrization of an ALTA text file (replaces its #PARAM_IN, or supplies a missing one):
    /// one of ours, an ALTA name, or raw (UNKNOWN) for plain coordinates.
    #[arg(long)]
    input_param: Option<String>,
    /// Keep only the retroreflection half.
    #[arg(long)]
    retro_half: bool,
    /// Tolerance for counting samples outside (default: the model's own).
    #[arg(long)]
    dt: Option<f64>,
    /// With --dt: relative tolerance.
    #[arg(long)]
    relative: bool,
    /// With a pack (`ratbrdf pack`): the material to check. Its channels are
    /// matched by name (r, g, b) with the data's, so a material whose pack
    /// kept some channels is checked on those.
    #[arg(long, value_name = "NAME")]
    material: Option<String>,
    /// Print JSON.
    #[arg(long)]
    json: bool,
    /// Also write the model's value at every sample of the data file (all
    /// samples, in the file's own coordinates, `--retro-half` not applied)
    /// as an ALTA text data file, as ALTA's `brdf2data --data-file` does.
    /// Written atomically.
    #[arg(long, value_name = "FILE")]
    values: Option<PathBuf>,
}

/// The model of `path`, or with `material` that material of the pack at
/// `path`.
fn load_model(path: &Path, material: Option<&str>) -> Result<ratbrdf::Model, ratbrdf::Error> {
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
fn on_model_channels(data: Dataset, model: &ratbrdf::Model, path: &Path) -> Result<Dataset, ratbrdf::Error> {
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

pub fn run(a: &EvalArgs) -> Result<ExitCode, ratbrdf::Error> {
    if let Some(o) = &a.values {
        ratbrdf::io::check_outputs(&[&a.model, &a.data], &[o])?;
    }
    let model = load_model(&a.model, a.material.as_deref())?;
    let data = on_model_channels(load_data(&a.data, a.input_param.as_deref())?, &model, &a.data)?;
    let mut s = FitSettings { parametrization: model.parametrization, ..FitSettings::default() };
    s.selection.retro_half = a.retro_half;
    let meta = |k: &str| model.meta.iter().find(|(kk, _)| kk == k).map(|(_, v)| v.clone());
    // Tolerance: explicit (the file's intervals are then not used), else the
    // model's own, as `fit` recorded it (docs/format.md, `meta` keys).
    s.tolerance.use_file_intervals = false;
    match a.dt {
        Some(dt) => {
            s.tolerance.dt = dt;
            s.tolerance.kind = if a.relative { ToleranceKind::Relative } else { ToleranceKind::Absolute };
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
    if s.tolerance.dt.is_nan() || s.tolerance.dt <= 0.0 || (a.dt.is_some() && !s.tolerance.dt.is_finite()) {
        return Err(ratbrdf::Error::Settings(format!("--dt must be a finite number > 0, got {}", s.tolerance.dt)));
    }
    let sel = ratbrdf::fit::select(&data, &s)?;
    if sel.data.len() < data.len() && !a.json {
        out!(
            "selection kept {} of {} samples ({} removed by --retro-half)",
            sel.data.len(),
            data.len(),
            data.len() - sel.data.len()
        );
    }
    if sel.data.nout != model.channels.len() {
        return Err(ratbrdf::Error::Settings(format!(
            "{} has {} channels but the model has {}",
            a.data.display(),
            sel.data.nout,
            model.channels.len()
        )));
    }
    let segs: Vec<(Vec<f64>, Vec<f64>)> =
        (0..sel.data.nout).map(|c| ratbrdf::fit::segments(&sel.data, c, &s, s.tolerance.dt)).collect();
    // The samples a fit with an outlier budget left out (meta `outlier`)
    // are left out here too, unless a tolerance of the user's own is asked for.
    let (masks, listed, found) = match a.dt {
        None => ratbrdf::fit::outlier_masks(&model, &sel.data),
        Some(_) => (vec![], 0, 0),
    };
    if listed > 0 && !a.json {
        out!(
            "outliers: the model lists {listed} samples it leaves outside (budget {}); {found} of them are in {}",
            meta("outlier_budget").unwrap_or_else(|| "?".into()),
            a.data.display()
        );
    }
    let v = ratbrdf::fit::verify_excluding(&model, &sel.data, &segs, s.qp.verify_grid, &masks);
    for w in ratbrdf::fit::data_warnings(&model, &sel.data) {
        note!("warning: {}: {w}", a.data.display());
    }
    if let Some(o) = &a.values {
        let values = ratbrdf::fit::model_values(&model, &data);
        ratbrdf::data::alta::write_alta(&values, o)?;
    }
    let names: Vec<String> = model.channels.iter().map(|c| c.name.clone()).collect();
    if a.json {
        out!("{}", serde_json::to_string_pretty(&v).expect("plain struct"));
    } else {
        print_verification(&v, &names);
    }
    // Exit 1 when the check fails (docs/guide.md, exit codes): scripts must not
    // take a model that leaves samples outside or has an unproven Q > 0.
    // A model fitted with the non-negativity proof (meta `nonneg` =
    // "proven") promises f >= 0 on its box: P >= 0 must be proven too.
    let nonneg = meta("nonneg").as_deref() == Some("proven");
    if !v.passes(nonneg) {
        let proven = v.positivity.iter().all(|p| p.is_proven());
        let sign = !nonneg || v.nonnegativity.iter().all(|p| p.is_proven());
        note!(
            "check failed: {} of {} samples outside their segments{}{}",
            v.outside,
            v.samples,
            if proven { "" } else { "; Q > 0 not proven on the box" },
            if sign { "" } else { "; P >= 0 (f >= 0) not proven on the box" }
        );
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}
