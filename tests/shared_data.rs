//! Fits of the team's real data in ../shared/data at the paper's setting
//! (absolute dt 0.5, positive, retro half). These take minutes, so they are
//! ignored by default:
//! `cargo test --release --test shared_data -- --ignored --nocapture`.
//! Every file must load; each fit either returns a model that passes the
//! independent verification, or reports honestly that none was found.

use ratbrdf::data::read_alta;
use ratbrdf::{fit, ChannelStatus, FitSettings, NoProgress, Parametrization};
use std::path::{Path, PathBuf};

fn shared(name: &str) -> Option<PathBuf> {
    let p = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/data").join(name);
    p.exists().then_some(p)
}

const FILES: [&str; 4] =
    ["retro-3M-jaune.dat", "retro-3M-jaune-dense.dat", "retro-gray-tape.dat", "retro-gray-tape-dense.dat"];

/// All four files load (their headers differ) with the sample counts of
/// ../shared/data/README.md. Not ignored: it is fast.
#[test]
fn all_shared_files_load() {
    let counts = [7397, 68579, 7405, 79707];
    for (f, n) in FILES.iter().zip(counts) {
        let Some(p) = shared(f) else {
            eprintln!("../shared/data/{f} absent: skipped");
            continue;
        };
        let d = read_alta(&p).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(d.len(), n, "{f}");
        assert_eq!(d.param, Parametrization::Native);
        assert_eq!(d.nout, 1);
    }
}

fn paper_fit(name: &str, param: Parametrization) {
    let Some(p) = shared(name) else {
        eprintln!("../shared/data/{name} absent: skipped");
        return;
    };
    let data = read_alta(&p).unwrap();
    let mut s = FitSettings { parametrization: param, ..FitSettings::default() };
    s.selection.retro_half = true;
    s.tolerance.dt = 0.5;
    s.tolerance.positive = true;
    let r = fit(&data, &s, &NoProgress).unwrap();
    let c = &r.channels[0];
    eprintln!(
        "{name} {param:?}: {:?}, best {:?}, {:.1} s",
        c.status,
        c.best.as_ref().map(|b| (b.np, b.nq, b.l2, b.linf)),
        r.seconds
    );
    match &r.model {
        Some(_) => {
            let v = r.verification.as_ref().unwrap();
            assert_eq!(v.outside, 0);
            assert!(v.q_min_rel > 0.0);
            assert_eq!(c.status, ChannelStatus::Fitted);
        }
        None => assert_ne!(c.status, ChannelStatus::Fitted),
    }
}

#[test]
#[ignore = "minutes: fits a large real data set"]
fn yellow_dense_back() {
    paper_fit("retro-3M-jaune-dense.dat", Parametrization::Back);
}

#[test]
#[ignore = "minutes: fits a large real data set"]
fn yellow_dense_light_view() {
    paper_fit("retro-3M-jaune-dense.dat", Parametrization::LightView);
}

#[test]
#[ignore = "minutes: fits a large real data set"]
fn gray_dense_back() {
    paper_fit("retro-gray-tape-dense.dat", Parametrization::Back);
}

#[test]
#[ignore = "minutes: fits a large real data set"]
fn gray_dense_light_view() {
    paper_fit("retro-gray-tape-dense.dat", Parametrization::LightView);
}

#[test]
#[ignore = "minutes: fits a real data set"]
fn yellow_sparse_back() {
    paper_fit("retro-3M-jaune.dat", Parametrization::Back);
}

#[test]
#[ignore = "minutes: fits a real data set"]
fn gray_sparse_back() {
    paper_fit("retro-gray-tape.dat", Parametrization::Back);
}
