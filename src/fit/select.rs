//! From a dataset to what one channel's fit needs: the samples the selection
//! keeps (in the fitting parametrization), the degree caps the samples
//! support, and each sample's vertical segment.

use super::settings::{DegreeCaps, FitSettings, Tolerance};
use crate::data::Dataset;
use crate::error::{Error, Result};
use ratbrdf_eval::basis::MAX_DEGREE;
use ratbrdf_eval::Parametrization;

/// Selected samples of one dataset, in the fitting parametrization.
#[derive(Clone, Debug)]
pub struct Selected {
    /// Samples kept, in the fitting parametrization.
    pub data: Dataset,
    /// Index in the original dataset of each kept sample.
    pub original: Vec<usize>,
}

/// Applies the selection of `settings` and converts to the fitting parametrization.
pub fn select(data: &Dataset, s: &FitSettings) -> Result<Selected> {
    if (data.param.is_raw() || s.parametrization.is_raw()) && data.param != s.parametrization {
        return Err(Error::Settings(format!(
            "{}: the data is in {} coordinates ({} inputs) but the fit asks for {} ({} inputs): raw coordinates \
             are fitted only as raw coordinates of their own dimension (--param raw)",
            data.source.display(),
            data.param.cli_name(),
            data.nin(),
            s.parametrization.cli_name(),
            s.parametrization.dim()
        )));
    }
    let native = if s.selection.retro_half { Some(data.to_param(Parametrization::Native)) } else { None };
    let fitp = data.to_param(s.parametrization);
    let dim = s.parametrization.dim();
    let keep: Vec<usize> = (0..data.len())
        .filter(|&i| {
            if let Some(nat) = &native {
                if nat.xi(i)[1] < 0.0 {
                    return false;
                }
            }
            let x = fitp.xi(i);
            let inside = |corner: &Option<Vec<f64>>, ge: bool| {
                corner.as_ref().is_none_or(|c| (0..dim).all(|j| if ge { x[j] >= c[j] } else { x[j] <= c[j] }))
            };
            inside(&s.selection.min, true) && inside(&s.selection.max, false)
        })
        .collect();
    if keep.is_empty() {
        return Err(Error::Data { path: data.source.clone(), msg: "the selection keeps no sample".into() });
    }
    let set: std::collections::HashSet<usize> = keep.iter().copied().collect();
    Ok(Selected { data: fitp.filter(|i| set.contains(&i)), original: keep })
}

/// Number of distinct values per dimension (values closer than 1e-9 of the
/// axis range count as one: the files round angles to 8 digits).
pub fn distinct_per_dim(data: &Dataset) -> Vec<usize> {
    let d = data.nin();
    (0..d)
        .map(|j| {
            let mut v: Vec<f64> = (0..data.len()).map(|i| data.xi(i)[j]).collect();
            v.sort_by(f64::total_cmp);
            let range = v.last().unwrap() - v[0];
            let eps = 1e-9 * range.max(1e-300);
            let mut count = 1;
            for w in v.windows(2) {
                if w[1] - w[0] > eps {
                    count += 1;
                }
            }
            count
        })
        .collect()
}

pub(crate) fn caps_for(sel: &Dataset, s: &FitSettings, notes: &mut Vec<String>) -> Vec<usize> {
    let distinct = distinct_per_dim(sel);
    let names = s.parametrization.coord_names();
    match &s.degree_caps {
        DegreeCaps::None => vec![MAX_DEGREE; sel.nin()],
        DegreeCaps::Manual(c) => c.clone(),
        DegreeCaps::Auto => distinct
            .iter()
            .enumerate()
            .map(|(j, &k)| {
                let cap = (k - 1).min(MAX_DEGREE);
                if cap < MAX_DEGREE {
                    notes.push(format!(
                        "degree in '{}' capped at {cap}: the samples take only {k} distinct values there",
                        names.get(j).copied().unwrap_or("?")
                    ));
                }
                cap
            })
            .collect(),
    }
}

/// Segments of channel `c` of the selected data: the file's intervals when
/// it has them and `s.tolerance.use_file_intervals`, else
/// [`Tolerance::segment`] of each value with half width `dt`.
pub fn segments(sel: &Dataset, c: usize, s: &FitSettings, dt: f64) -> (Vec<f64>, Vec<f64>) {
    let n = sel.len();
    let mut lo = Vec::with_capacity(n);
    let mut hi = Vec::with_capacity(n);
    let tol = Tolerance { dt, ..s.tolerance.clone() };
    for i in 0..n {
        let [l, h] = match (&sel.bounds, s.tolerance.use_file_intervals) {
            // Intervals stored in the file are used as they are.
            (Some(b), true) => b[i * sel.nout + c],
            _ => tol.segment(sel.yi(i, c)),
        };
        lo.push(l);
        hi.push(h);
    }
    (lo, hi)
}

pub(crate) fn channel_name(data: &Dataset, c: usize) -> String {
    if data.nout == 3 {
        ["r", "g", "b"][c].to_string()
    } else {
        c.to_string()
    }
}
