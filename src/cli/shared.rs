//! What several verbs share: reading data with an optional input
//! parametrization, printing a verification.

use ratbrdf::data::Dataset;
use ratbrdf::fit::Verification;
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
