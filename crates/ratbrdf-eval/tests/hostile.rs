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
