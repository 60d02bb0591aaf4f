//! Issue 13: every decoder and reader of untrusted bytes (model files in
//! both encodings, packs, every data format, the scene and batch manifests), fed random
//! byte edits of valid files and arbitrary bytes, returns a value or an
//! error (naming the file, for the readers that know it); a decoded model
//! passes its check and round-trips. A panic or abort fails the test. The
//! stable counterpart of the coverage-guided targets in `fuzz/`.

use proptest::prelude::*;
use ratbrdf::data::{alta, csv, merl, rbdata};
use ratbrdf::eval::{format, pack};
use std::path::Path;

const NAME: &str = "hostile-input.dat";

fn path() -> &'static Path {
    Path::new(NAME)
}

/// The first 40 lines of the bundled data file (header and samples).
fn alta_text() -> Vec<u8> {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("data/retro-3M-jaune.dat")).unwrap();
    text.lines().take(40).collect::<Vec<_>>().join("\n").into_bytes()
}

const CSV: &str = "tl,tv_cos_dphi,tv_sin_dphi,r,g,b,lo_r,hi_r,lo_g,hi_g,lo_b,hi_b\n\
                   0.1,0.2,0.3,1,2,3,0.5,1.5,1.5,2.5,2.5,3.5\n0.2,0.1,-0.3,1.1,2.1,3.1,1,1.2,2,2.2,3,3.2\n";

const MANIFEST: &str = "[[material]]\nname = \"tape\"\nmodel = \"m.rbrdf\"\nchannels = [\"0\", 1]\n\
                        max_error = 0.01\ndata = \"d.dat\"\n\n[[material]]\nname = \"paint\"\nmodel = \"p.json\"\n";

const BATCH_MANIFEST: &str = "[defaults]\ndt = [0.5, 1.0]\nretro-half = true\n\n[[material]]\nname = \"tape\"\n\
                              data = \"d.dat\"\nchannels = [\"r\", 1]\nparam = [\"back\", \"light-view\"]\n\
                              prune = { smallest = 4 }\n\n[[material]]\nname = \"merl\"\ndata = \"m.binary\"\n";

/// Up to 8 edits: overwrite a byte, insert one, delete one, or cut the tail.
fn mutate(mut b: Vec<u8>, edits: &[(u8, usize, u8)]) -> Vec<u8> {
    for &(kind, at, v) in edits {
        if b.is_empty() {
            break;
        }
        let i = at % b.len();
        match kind % 4 {
            0 => b[i] = v,
            1 => b.insert(i, v),
            2 => {
                b.remove(i);
            }
            _ => b.truncate(i),
        }
    }
    b
}

/// An error must name the file it is about.
fn names_the_file<T>(r: ratbrdf::Result<T>) -> Result<(), TestCaseError> {
    if let Err(e) = r {
        let m = e.to_string();
        prop_assert!(m.contains(NAME), "error without the file name: {m}");
    }
    Ok(())
}

fn edits() -> impl Strategy<Value = Vec<(u8, usize, u8)>> {
    proptest::collection::vec((any::<u8>(), any::<usize>(), any::<u8>()), 1..8)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 1500, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn mutated_alta_text(e in edits()) {
        let b = mutate(alta_text(), &e);
        names_the_file(alta::parse_alta(&String::from_utf8_lossy(&b), path(), None))?;
        // The same bytes through the binary reader, which must refuse text.
        names_the_file(alta::parse_alta_binary(&b, path(), None))?;
    }

    #[test]
    fn mutated_csv(e in edits()) {
        let b = mutate(CSV.as_bytes().to_vec(), &e);
        names_the_file(csv::parse_csv(&String::from_utf8_lossy(&b), path()))?;
    }

    #[test]
    fn mutated_rbdata(e in edits()) {
        let good = csv::parse_csv(CSV, path()).unwrap();
        let b = mutate(rbdata::encode_rbdata(&good).unwrap(), &e);
        names_the_file(rbdata::decode_rbdata(&b, path()))?;
    }

    #[test]
    fn arbitrary_binary_data(b in proptest::collection::vec(any::<u8>(), 0..600)) {
        names_the_file(alta::parse_alta_binary(&b, path(), None))?;
        names_the_file(rbdata::decode_rbdata(&b, path()))?;
        names_the_file(merl::parse_merl(&b, path()).map(|_| ()))?;
    }

    #[test]
    fn mutated_manifest(e in edits()) {
        let b = mutate(MANIFEST.as_bytes().to_vec(), &e);
        names_the_file(ratbrdf::output::scene::parse_manifest(&String::from_utf8_lossy(&b), path()))?;
    }

    #[test]
    fn mutated_batch_manifest(e in edits()) {
        let b = mutate(BATCH_MANIFEST.as_bytes().to_vec(), &e);
        names_the_file(ratbrdf::batch::parse_manifest(&String::from_utf8_lossy(&b), path()))?;
    }

    #[test]
    fn mutated_models_and_packs(e in edits()) {
        let (bin, json, p) = model_bytes();
        decoded_is_sound(&mutate(bin, &e));
        decoded_is_sound(&mutate(json, &e));
        if let Ok(pk) = pack::decode(&mutate(p, &e)) {
            prop_assert!(!pk.is_empty());
        }
    }
}

/// The committed reference model in both encodings, and a pack of it twice.
fn model_bytes() -> (Vec<u8>, Vec<u8>, Vec<u8>) {
    static BYTES: std::sync::OnceLock<(Vec<u8>, Vec<u8>, Vec<u8>)> = std::sync::OnceLock::new();
    BYTES
        .get_or_init(|| {
            let m =
                ratbrdf::eval::load(Path::new(env!("CARGO_MANIFEST_DIR")).join("data/reference-model.json")).unwrap();
            let bin = format::encode_binary(&m).unwrap();
            let json = format::encode_json(&m).unwrap().into_bytes();
            let p = pack::encode(&pack::Pack::new(vec![("a".into(), m.clone()), ("b".into(), m)]).unwrap());
            (bin, json, p.unwrap())
        })
        .clone()
}

/// A decoded model passes its check, evaluates, and survives a round trip.
fn decoded_is_sound(bytes: &[u8]) {
    if let Ok(m) = format::decode(bytes) {
        m.check().expect("a decoded model passes its check");
        let again = format::decode(&format::encode_binary(&m).unwrap()).unwrap();
        assert_eq!(again, m);
        let _ = m.evaluator().eval(0, [0.3, 0.0, 0.95], [-0.2, 0.1, 0.97]);
    }
}
