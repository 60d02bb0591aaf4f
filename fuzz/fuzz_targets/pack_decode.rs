//! Scene packs (`ratbrdf_eval::pack::decode`): any input is a pack or an error.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|bytes: &[u8]| {
    let _ = ratbrdf_eval::pack::decode(bytes);
});
