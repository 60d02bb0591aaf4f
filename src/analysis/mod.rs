//! The paper's analysis as tools (Belcour et al. 2014, sections 3.D, 4, 5):
//! moment analysis of the retroreflective lobe per incidence, the
//! parametric retroreflection models, their nonlinear least-squares fits,
//! and the model comparison of the paper's Table 1.
//!
//! * [`moments`]: central moments of the lobe in the planar part of a
//!   parametrization, per incidence, and the anisotropy ratio (Figure 6).
//! * [`parametric`]: Lafortune, retro Blinn, retro Beckmann and retro ABC
//!   lobes in either retro cosine, with the retro Schlick Fresnel term,
//!   Smith shadowing and a diffuse term, as evaluable types with parameter
//!   vectors, bounds and analytic derivatives.
//! * [`nlfit`]: Levenberg-Marquardt fits of those models on the same sample
//!   selection as the rational fit, from several deterministic starts.
//! * [`compare`]: every parametric model in both cosines and the rational
//!   fit in both parametrizations, and the paper's published Table 1.
//! * [`frontier`]: the error-size frontier, the smallest guaranteed max
//!   error and its L2 per coefficient count and term family, against the
//!   paper's Table 1 point.
//!
//! `docs/analysis.md` has the formulas, the interpolation and the
//! quadrature. Like the rest of the library, nothing here prints: invalid
//! input is an `Err`, numerical outcomes are statuses in the reports.

pub mod compare;
pub mod frontier;
pub mod moments;
pub mod nlfit;
pub mod parametric;

/// Distinct incidences `theta_l` of a list of values (radians): values
/// closer than `1e-6` rad to the previous distinct value belong to it. The
/// files round angles to 8 digits, so this separates incidences cleanly.
/// Returns, per incidence in increasing order, the mean `theta_l` and the
/// indices of its values.
pub fn group_incidences(theta_l: &[f64]) -> Vec<(f64, Vec<usize>)> {
    let mut order: Vec<usize> = (0..theta_l.len()).collect();
    order.sort_by(|&a, &b| theta_l[a].total_cmp(&theta_l[b]).then(a.cmp(&b)));
    let mut out: Vec<(f64, Vec<usize>)> = vec![];
    let mut last = f64::NEG_INFINITY;
    for i in order {
        let t = theta_l[i];
        if out.is_empty() || t - last > 1e-6 {
            out.push((0.0, vec![]));
        }
        last = t;
        out.last_mut().expect("pushed above").1.push(i);
    }
    for (mean, idx) in &mut out {
        *mean = idx.iter().map(|&i| theta_l[i]).sum::<f64>() / idx.len() as f64;
        idx.sort_unstable();
    }
    out
}

#[cfg(test)]
mod tests {
    #[test]
    #[allow(clippy::approx_constant, reason = "incidences as the data files round them (60 degrees to 8 digits)")]
    fn incidences_are_grouped() {
        let t = [0.5, 0.26179939, 0.5 + 1e-9, 1.04719755, 0.26179938];
        let g = super::group_incidences(&t);
        assert_eq!(g.len(), 3);
        assert_eq!(g[0].1, vec![1, 4]);
        assert_eq!(g[1].1, vec![0, 2]);
        assert!((g[2].0 - 1.04719755).abs() < 1e-15);
    }
}
