//! The verdict fixture: per-split verdicts recorded before the speed work
//! (`fixtures/verdicts-526099d.csv`, every split of sizes 24, 48 and 65 at
//! dt 0.5 and 1.0 on the sparse and dense yellow and the dense gray file).
//! A solver or search change may make an undecided split decided; it must
//! never change a certified verdict (feasible or infeasible). The one
//! exception, `fixtures/unproven-526099d.csv`, lists the splits whose
//! recorded "infeasible" came from the old unchecked rule and that no
//! checked certificate confirms: they may be undecided, never feasible.
//! The other, `fixtures/thin-feasible-2026-12-21.csv`, lists recorded
//! infeasible splits that have a fit thinner than their certificate's proof
//! margin (the certificate rules out only thicker ones): they may be
//! feasible, with a fit below that margin.
//!
//! The answers fixture (`fixtures/answers-69f5c32.csv`) records the sizes a
//! few minimal-count searches answer; a change may make them smaller, never
//! larger (see `replay_answers` for why the verdicts alone do not suffice).

use crate::common::data_file;
use ratbrdf::data::read_alta;
use ratbrdf::fit::SplitStatus;
use ratbrdf::{fit, FitSettings, NoProgress, Parametrization, SearchMode};
use std::collections::BTreeMap;
use std::path::Path;

/// `(data, dt, n)` -> `np` -> recorded verdict.
type Fixture = BTreeMap<(String, String, usize), BTreeMap<usize, String>>;

/// The data rows of the committed CSV `solver-tests/fixtures/<file>`
/// (after its `#` comments and its header), each with `fields` fields.
fn fixture_rows(file: &str, fields: usize) -> Vec<Vec<String>> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("solver-tests/fixtures").join(file);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("the committed {file}: {e}"));
    text.lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
        .map(|line| {
            let f: Vec<String> = line.split(',').map(str::to_string).collect();
            assert_eq!(f.len(), fields, "{file}: {line}");
            f
        })
        .collect()
}

fn fixture() -> Fixture {
    let mut out = Fixture::new();
    for f in fixture_rows("verdicts-526099d.csv", 7) {
        let key = (f[0].clone(), f[1].clone(), f[2].parse().unwrap());
        out.entry(key).or_default().insert(f[3].parse().unwrap(), f[5].clone());
    }
    out
}

/// `(data, dt, n, np)` of the splits whose recorded "infeasible" was never a
/// proof (`fixtures/unproven-526099d.csv`): they may now be undecided.
fn unproven() -> Vec<(String, String, usize, usize)> {
    fixture_rows("unproven-526099d.csv", 4)
        .into_iter()
        .map(|f| (f[0].clone(), f[1].clone(), f[2].parse().unwrap(), f[3].parse().unwrap()))
        .collect()
}

/// `(data, dt, n, np)` -> proof margin of the splits recorded infeasible
/// that have a thinner fit (`fixtures/thin-feasible-2026-12-21.csv`): they
/// may be found feasible, with a fit below that margin.
fn thin_feasible() -> BTreeMap<(String, String, usize, usize), f64> {
    fixture_rows("thin-feasible-2026-12-21.csv", 6)
        .into_iter()
        .map(|f| ((f[0].clone(), f[1].clone(), f[2].parse().unwrap(), f[3].parse().unwrap()), f[4].parse().unwrap()))
        .collect()
}

fn verdict(s: SplitStatus) -> &'static str {
    match s {
        SplitStatus::Feasible => "feasible",
        SplitStatus::Infeasible => "infeasible",
        _ => "undecided",
    }
}

/// Re-runs the fixture's sizes for which `pick` holds and returns every
/// certified verdict that changed.
///
/// The fixture was recorded without the non-negativity proof (`P >= 0` on
/// the box, 2026-12-17), so `nonneg_proof = false` replays the recorded
/// problem and every certified verdict must match. With `true` the problem
/// has more rows: a recorded feasible split may turn infeasible or
/// undecided, but a split certified infeasible must never turn feasible (a
/// fit meeting more constraints would meet the recorded ones).
fn replay(pick: impl Fn(&str, &str, usize) -> bool, nonneg_proof: bool) -> (usize, Vec<String>) {
    let mut checked = 0;
    let mut changed = vec![];
    let unproven = unproven();
    let thin = thin_feasible();
    for ((name, dt, n), want) in fixture() {
        if !pick(&name, &dt, n) {
            continue;
        }
        let Some(path) = data_file(&name) else {
            eprintln!("skipping {name}: not in data/ or ../shared/data");
            continue;
        };
        let data = read_alta(&path).unwrap();
        let mut s = FitSettings {
            parametrization: Parametrization::Back,
            mode: SearchMode::Fixed(n),
            ..FitSettings::default()
        };
        s.tolerance.dt = dt.parse().unwrap();
        s.selection.retro_half = true;
        // Verdicts come from the min-norm loop under either objective; the
        // L2 objective only polishes feasible fits afterwards (not needed here).
        s.qp.objective = ratbrdf::Objective::MinNorm;
        s.qp.nonneg_proof = nonneg_proof;
        let rep = fit(&data, &s, &NoProgress).unwrap();
        let got: BTreeMap<usize, (&str, f64)> =
            rep.channels[0].sizes[0].splits.iter().map(|r| (r.np, (verdict(r.status), r.fit_margin))).collect();
        assert_eq!(got.len(), want.len(), "{name} dt {dt} N {n}: split count");
        for (np, w) in &want {
            checked += 1;
            let (g, fit_margin) = got[np];
            let thin_fit = thin
                .get(&(name.clone(), dt.clone(), n, *np))
                .is_some_and(|&proof| g == "feasible" && fit_margin < proof);
            let excused = *w == "infeasible"
                && ((g == "undecided" && unproven.iter().any(|u| (&u.0, &u.1, u.2, u.3) == (&name, &dt, n, *np)))
                    || thin_fit);
            let broken = if nonneg_proof { *w == "infeasible" && g == "feasible" } else { w != "undecided" && g != w };
            if broken && !excused {
                changed.push(format!("{name} dt {dt} N {n} np {np}: recorded {w}, now {g}"));
            }
        }
        if let Some(m) = &rep.model {
            // Every returned model is verified against every sample.
            assert_eq!(rep.verification.as_ref().unwrap().outside, 0);
            assert!(m.channels[0].coeff_count() == n);
        }
    }
    (checked, changed)
}

/// The sparse yellow file (bundled) and the cheap dense cases, every time.
#[test]
fn certified_verdicts_are_kept() {
    let (checked, changed) = replay(
        |name, dt, n| {
            name == "retro-3M-jaune"
                || dt == "0.5"
                || (dt == "1.0" && n == 24)
                || (name == "retro-gray-tape-dense" && n <= 48)
        },
        false,
    );
    assert!(checked >= 6 * 45, "checked only {checked} splits");
    assert!(changed.is_empty(), "certified verdicts changed:\n{}", changed.join("\n"));
}

/// The rest of the fixture (dense files at dt 1.0, N = 48 and 65, where
/// most splits are feasible): minutes, so run on demand with
/// `cargo test --release --test solver -- --ignored verdicts`.
#[test]
#[ignore]
fn certified_verdicts_are_kept_dense() {
    let (_, changed) = replay(
        |name, dt, n| {
            name != "retro-3M-jaune" && dt == "1.0" && n >= 48 && !(name == "retro-gray-tape-dense" && n == 48)
        },
        false,
    );
    assert!(changed.is_empty(), "certified verdicts changed:\n{}", changed.join("\n"));
}

/// With the non-negativity proof on (the default), no split of the bundled
/// file that the fixture certifies infeasible becomes feasible.
#[test]
fn nonneg_proof_keeps_infeasible_splits_infeasible() {
    let (checked, changed) = replay(|name, _, _| name == "retro-3M-jaune", true);
    assert!(checked >= 3 * 45, "checked only {checked} splits");
    assert!(changed.is_empty(), "splits certified infeasible became feasible:\n{}", changed.join("\n"));
}

/// One row of `fixtures/answers-69f5c32.csv`: a minimal-count search and
/// the size it answered.
struct Answer {
    data: String,
    param: Parametrization,
    basis: ratbrdf::Basis,
    separable: bool,
    dt: f64,
    max_coeffs: usize,
    answer: usize,
    tier: String,
}

/// A fixture field by the kebab-case name its type's serde derive gives it
/// (`back`, `light-view`, `chebyshev`, `legendre`, ...).
fn by_name<T: serde::de::DeserializeOwned>(name: &str) -> T {
    serde_json::from_value(serde_json::Value::String(name.to_string()))
        .unwrap_or_else(|e| panic!("{name} in answers-69f5c32.csv: {e}"))
}

fn answers() -> Vec<Answer> {
    fixture_rows("answers-69f5c32.csv", 8)
        .into_iter()
        .map(|f| Answer {
            param: by_name(&f[1]),
            basis: by_name(&f[2]),
            separable: f[3].parse().unwrap(),
            dt: f[4].parse().unwrap(),
            max_coeffs: f[5].parse().unwrap(),
            answer: f[6].parse().unwrap(),
            tier: f[7].clone(),
            data: f[0].clone(),
        })
        .collect()
}

/// Runs the searches of the answers fixture in `tier` and returns those
/// whose answer grew (or that no longer fit), with the number run.
///
/// Why this exists beside the verdict fixture: next to the minimal size
/// the yellow dense file has splits whose fits have margins near 1e-10
/// while infeasibility proofs reach only about 1e-5. A change of the
/// active-set path can then certify such a split infeasible, which is
/// consistent with the proof's margin and so passes the verdict fixture,
/// yet the answer grows by a coefficient (docs/benchmarks.md, 2026-12-21).
fn replay_answers(tier: &str) -> (usize, Vec<String>) {
    let mut run = 0;
    let mut grew = vec![];
    for a in answers().into_iter().filter(|a| a.tier == tier) {
        let Some(path) = data_file(&a.data) else {
            eprintln!("skipping {}: not in data/ or ../shared/data", a.data);
            continue;
        };
        let data = read_alta(&path).unwrap();
        let mut s = FitSettings {
            parametrization: a.param,
            basis: a.basis,
            separable: a.separable,
            max_coeffs: a.max_coeffs,
            ..FitSettings::default()
        };
        s.tolerance.dt = a.dt;
        s.selection.retro_half = true;
        let rep = fit(&data, &s, &NoProgress).unwrap();
        run += 1;
        let what = format!("{} {:?} {:?} separable {} dt {}", a.data, a.param, a.basis, a.separable, a.dt);
        match &rep.model {
            Some(m) => {
                // The answer is verified against every sample, as any model.
                assert_eq!(rep.verification.as_ref().unwrap().outside, 0, "{what}");
                let n = m.channels[0].coeff_count();
                if n > a.answer {
                    grew.push(format!("{what}: N = {n}, recorded {}", a.answer));
                }
            }
            None => grew.push(format!("{what}: no fit, recorded N = {}", a.answer)),
        }
    }
    (run, grew)
}

/// The quick searches of the answers fixture (the bundled default job, the
/// bundled light-view Legendre search at dt 1.0, about 10-20 s, and three
/// dense configurations at dt 1.0, a few seconds each): no answer may
/// grow.
#[test]
fn search_answers_do_not_grow() {
    let (run, grew) = replay_answers("quick");
    assert!(run >= 1, "the bundled file's search must run");
    assert!(grew.is_empty(), "answers grew:\n{}", grew.join("\n"));
}

/// A cold recheck below the answer that finds a fit drops the completion
/// of the size above (it is no longer the answer), however far that got
/// beside the recheck. The dense search at dt 0.5 of the answers fixture
/// goes that way (N = 65 feasible, then N = 64 through the cold recheck of
/// 22/42): one thread, where the completion never starts, and two, where
/// it runs beside the recheck, give the same sizes, per-split outcomes and
/// model. About a minute; on demand with
/// `cargo test --release --test solver -- --ignored recheck`.
#[test]
#[ignore]
fn a_recheck_that_finds_a_fit_drops_the_completion_above_alike_on_any_thread_count() {
    let Some(path) = data_file("retro-3M-jaune-dense") else {
        eprintln!("skipping: retro-3M-jaune-dense not in ../shared/data");
        return;
    };
    let data = read_alta(&path).unwrap();
    let mut s = FitSettings { parametrization: Parametrization::Back, ..FitSettings::default() };
    s.tolerance.dt = 0.5;
    s.selection.retro_half = true;
    s.threads = 1;
    let one = fit(&data, &s, &NoProgress).unwrap();
    s.threads = 2;
    let two = fit(&data, &s, &NoProgress).unwrap();
    let n = one.model.as_ref().expect("a verified model").channels[0].coeff_count();
    // The path under test: the size above the answer was feasible and kept
    // only its verdict-mode splits, not all n of them.
    let above = one.channels[0].sizes.iter().find(|z| z.n == n + 1).expect("the size above the answer was probed");
    assert_eq!(above.verdict, ratbrdf::fit::SizeVerdict::Feasible);
    assert!(above.splits.len() < n, "the size above was completed: {} splits", above.splits.len());
    assert_eq!(one.model, two.model);
    assert_eq!(crate::common::split_outcomes(&one), crate::common::split_outcomes(&two));
}

/// The dense search at the paper's tolerance (about a minute): run on
/// demand with `cargo test --release --test solver -- --ignored answers`.
#[test]
#[ignore]
fn search_answers_do_not_grow_dense() {
    let (_, grew) = replay_answers("dense");
    assert!(grew.is_empty(), "answers grew:\n{}", grew.join("\n"));
}
