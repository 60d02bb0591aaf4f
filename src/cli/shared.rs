//! What several verbs share: reading data with an optional input
//! parametrization, printing a verification.

use ratbrdf::data::Dataset;
use ratbrdf::fit::Verification;
use ratbrdf::output::models;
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
