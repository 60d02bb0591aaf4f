//! `ratbrdf eval`: a model checked against a data file.

use super::shared::{load_data, load_model, on_model_channels, print_verification};
use clap::Args;
use std::path::PathBuf;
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

pub fn run(a: &EvalArgs) -> Result<ExitCode, ratbrdf::Error> {
    if let Some(o) = &a.values {
        ratbrdf::io::check_outputs(&[&a.model, &a.data], &[o])?;
    }
    let model = load_model(&a.model, a.material.as_deref())?;
    let data = on_model_channels(load_data(&a.data, a.input_param.as_deref())?, &model, &a.data)?;
    let s = ratbrdf::output::models::recorded_settings(&model, a.dt, a.relative, a.retro_half)?;
    let meta = |k: &str| model.meta.iter().find(|(kk, _)| kk == k).map(|(_, v)| v.clone());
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
