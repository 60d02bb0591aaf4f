//! Data files as `fit`, `eval` and `convert` read them: the first byte picks
//! the reader (ALTA text, ALTA binary, CSV, `.rbdata`, MERL), the rest is the
//! file. Any input is a dataset or an error naming the file.
#![no_main]
use libfuzzer_sys::fuzz_target;
use ratbrdf::data::{alta, csv, merl, rbdata};
use std::path::Path;

fuzz_target!(|input: &[u8]| {
    let Some((&which, bytes)) = input.split_first() else { return };
    let p = Path::new("fuzz.dat");
    match which % 5 {
        0 => {
            if let Ok(t) = std::str::from_utf8(bytes) {
                let _ = alta::parse_alta(t, p, None);
            }
        }
        1 => {
            let _ = alta::parse_alta_binary(bytes, p, None);
        }
        2 => {
            if let Ok(t) = std::str::from_utf8(bytes) {
                let _ = csv::parse_csv(t, p);
            }
        }
        3 => {
            let _ = rbdata::decode_rbdata(bytes, p);
        }
        _ => {
            let _ = merl::parse_merl(bytes, p);
        }
    }
});
