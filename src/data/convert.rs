//! `ratbrdf convert`'s library side: read a data file in any form, convert
//! it to another parametrization, write it in the form the output's
//! extension names, and say what the output form does not keep.

use super::formats::{read_data_with, write_data, DataFormat};
use crate::error::{Error, Result};
use ratbrdf_eval::Parametrization;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// What [`convert`] did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConvertReport {
    /// Input file.
    pub input: PathBuf,
    /// Output file.
    pub output: PathBuf,
    /// Input form.
    pub from: DataFormat,
    /// Output form.
    pub to: DataFormat,
    /// Input parametrization.
    pub param_from: Parametrization,
    /// Output parametrization.
    pub param_to: Parametrization,
    /// Samples written.
    pub samples: usize,
    /// Output channels.
    pub nout: usize,
    /// What the output form or parametrization does not keep.
    pub notes: Vec<String>,
}

/// Reads `input`, converts to `param` (if given), writes `output`; forms
/// follow the extensions. `input_param` as in [`read_data_with`].
pub fn convert(
    input: &Path,
    output: &Path,
    param: Option<Parametrization>,
    input_param: Option<Parametrization>,
) -> Result<ConvertReport> {
    let (from, to) = (DataFormat::detect(input)?, DataFormat::from_path(output)?);
    if to == DataFormat::Merl {
        return Err(Error::Settings(format!(
            "{}: MERL files are read only: write .dat, .csv or .rbdata",
            output.display()
        )));
    }
    let data = read_data_with(input, input_param)?;
    let param_to = param.unwrap_or(data.param);
    if param_to != data.param && (param_to.is_raw() || data.param.is_raw()) {
        data.require_directions(&format!("converting to {}", param_to.cli_name()))?;
        return Err(Error::Settings(format!(
            "{}: coordinates with directions cannot become raw coordinates: leave out --param",
            input.display()
        )));
    }
    let mut notes = vec![];
    if data.param == Parametrization::Cartesian && param_to != Parametrization::Cartesian {
        notes.push("the 3-D parametrizations are isotropic: the light's azimuth is not kept".into());
    }
    if param_to != data.param {
        notes.push(format!(
            "coordinates converted {} -> {} through directions (out-of-range coordinates are clamped)",
            data.param.cli_name(),
            param_to.cli_name()
        ));
    }
    let out = data.to_param(param_to);
    if to == DataFormat::Csv {
        if let Some(po) = &out.param_out {
            notes.push(format!("CSV does not keep #PARAM_OUT ({po})"));
        }
        if !out.meta.is_empty() {
            notes.push(format!("CSV does not keep the {} other header line(s)", out.meta.len()));
        }
    }
    write_data(&out, output)?;
    Ok(ConvertReport {
        input: input.into(),
        output: output.into(),
        from,
        to,
        param_from: data.param,
        param_to,
        samples: out.len(),
        nout: out.nout,
        notes,
    })
}
