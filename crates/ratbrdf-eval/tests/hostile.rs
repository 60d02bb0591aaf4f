//! Corrupt length prefixes are decode errors, not allocations (issue 13,
//! item 1): the reproducers claimed 2^60 and 2^64 - 1 bytes and aborted or
//! panicked before the decoders had limits.

fn hex(s: &str) -> Vec<u8> {
    (0..s.len()).step_by(2).map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap()).collect()
}

#[test]
fn model_length_bombs_are_errors() {
    for h in ["5242524446000d0a0100fd0000000000000010", "5242524446000d0a0100fdffffffffffffffff"] {
        let e = ratbrdf_eval::format::decode(&hex(h)).unwrap_err();
        assert!(matches!(e, ratbrdf_eval::FormatError::Binary(_)), "{h}: {e}");
    }
}

#[test]
fn pack_length_bombs_are_errors() {
    for h in ["52425041434b000a0100fd0000000000000010", "52425041434b000a0100fdffffffffffffffff"] {
        assert!(ratbrdf_eval::pack::decode(&hex(h)).is_err(), "{h}");
    }
}

fn reference() -> ratbrdf_eval::Model {
    let p = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/reference-model.json");
    ratbrdf_eval::load(p).expect("the committed reference model")
}

/// Issue 13, item 9: models that load but cannot be evaluated or re-encoded
/// are refused by `Model::check`, so by every decoder and encoder.
#[test]
fn degenerate_models_are_refused() {
    let mut m = reference();
    m.channels[0].q.coeffs.iter_mut().for_each(|c| *c = 0.0);
    let e = m.check().unwrap_err();
    assert!(e.contains("identically zero"), "{e}");
    let bytes = {
        let mut ok = reference();
        ok.channels[0].q.coeffs.iter_mut().for_each(|c| *c = 0.0);
        serde_json::to_string(&ratbrdf_eval::format::ModelFileV1::from(&ok)).unwrap()
    };
    assert!(ratbrdf_eval::format::decode(bytes.as_bytes()).unwrap_err().to_string().contains("identically zero"));

    let mut m = reference();
    m.channels[0].stats.linf = f64::NAN;
    assert!(m.check().unwrap_err().contains("finite"));
    assert!(ratbrdf_eval::format::encode_json(&m).is_err(), "a NaN would be written as null");
    assert!(ratbrdf_eval::format::encode_binary(&m).is_err());

    let mut m = reference();
    let k = m.channels[0].p.indices[0].clone();
    m.channels[0].p.indices = vec![k; ratbrdf_eval::model::MAX_TERMS + 1];
    m.channels[0].p.coeffs = vec![0.0; ratbrdf_eval::model::MAX_TERMS + 1];
    assert!(m.check().unwrap_err().contains("more than the limit"));
}

/// A JSON file with another format tag says so, not "not a model".
#[test]
fn wrong_format_tag_is_named() {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/reference-model.json"),
    )
    .unwrap()
    .replacen("ratbrdf-model", "ratbrdf-pack", 1);
    let e = ratbrdf_eval::format::decode(text.as_bytes()).unwrap_err().to_string();
    assert!(e.contains("format tag 'ratbrdf-pack'"), "{e}");
}

mod mutations {
    //! A stable-toolchain fuzz pass over the decoders (the coverage-guided
    //! targets are in `fuzz/`, which needs cargo-fuzz): random byte edits of
    //! the committed reference model, in both encodings, and of a pack of it.
    //! Every input must decode to a model that passes its check and
    //! round-trips, or be an error; a panic or abort fails the test.
    use proptest::prelude::*;
    use ratbrdf_eval::{format, pack};

    fn model_bytes() -> (Vec<u8>, Vec<u8>, Vec<u8>) {
        static BYTES: std::sync::OnceLock<(Vec<u8>, Vec<u8>, Vec<u8>)> = std::sync::OnceLock::new();
        BYTES
            .get_or_init(|| {
                let m = super::reference();
                let bin = format::encode_binary(&m).unwrap();
                let json = format::encode_json(&m).unwrap().into_bytes();
                let p = pack::encode(&pack::Pack::new(vec![("a".into(), m.clone()), ("b".into(), m)]).unwrap());
                (bin, json, p.unwrap())
            })
            .clone()
    }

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

    fn decoded_is_sound(bytes: &[u8]) {
        if let Ok(m) = format::decode(bytes) {
            m.check().expect("a decoded model passes its check");
            let again = format::decode(&format::encode_binary(&m).unwrap()).unwrap();
            assert_eq!(again.channels.len(), m.channels.len());
            let ev = m.evaluator();
            let _ = ev.eval(0, [0.3, 0.0, 0.95], [-0.2, 0.1, 0.97]);
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 3000, failure_persistence: None, ..ProptestConfig::default() })]

        #[test]
        fn mutated_files_decode_or_fail_cleanly(
            edits in proptest::collection::vec((any::<u8>(), any::<usize>(), any::<u8>()), 1..8),
        ) {
            let (bin, json, p) = model_bytes();
            decoded_is_sound(&mutate(bin, &edits));
            decoded_is_sound(&mutate(json, &edits));
            if let Ok(pk) = pack::decode(&mutate(p, &edits)) {
                prop_assert!(!pk.is_empty());
            }
        }
    }
}
