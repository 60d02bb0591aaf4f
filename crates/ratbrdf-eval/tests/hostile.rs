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

/// A claim below the decoder's 256 MiB limit but far beyond what the file
/// holds (192 MiB in a 15-byte file) is refused by the claim check, not
/// allocated and then found missing (it aborted under a memory cap).
#[test]
fn claims_beyond_the_input_are_refused_before_allocation() {
    let e = ratbrdf_eval::format::decode(&hex("5242524446000d0a0100fc0000000c")).unwrap_err().to_string();
    assert!(e.contains("claims more memory than a file of this size can hold"), "{e}");
    let e = ratbrdf_eval::pack::decode(&hex("52425041434b000a0100fc0000000c")).unwrap_err().to_string();
    assert!(e.contains("claims more memory"), "{e}");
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
