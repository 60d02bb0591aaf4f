//! Certified and stiff fitting cases (the full set is being written).

use ratbrdf::data::parse_alta;
use ratbrdf::{fit, ChannelStatus, FitSettings, NoProgress};
use std::path::Path;

/// Conflicting duplicate samples (same direction, values 1 and 3, dt 0.1):
/// no function meets both segments, at any size: a NoFit status, not an error.
#[test]
fn conflicting_duplicates_are_infeasible() {
    let text = "#DIM 3 1\n#PARAM_IN ISOTROPIC_TL_TV_PROJ_DPHI\n0.5 0.1 0 1\n0.5 0.1 0 3\n0.7 0.2 0 1\n";
    let data = parse_alta(text, Path::new("dup.dat"), None).unwrap();
    let mut s = FitSettings { max_coeffs: 8, ..FitSettings::default() };
    s.tolerance.dt = 0.1;
    let r = fit(&data, &s, &NoProgress).unwrap();
    assert_eq!(r.channels[0].status, ChannelStatus::NoFit);
    assert!(r.model.is_none());
}
