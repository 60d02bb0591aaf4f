//! Scene manifests (`ratbrdf pack`'s TOML, `output::scene::parse_manifest`):
//! any text is a manifest or an error naming the file.
#![no_main]
use libfuzzer_sys::fuzz_target;

fuzz_target!(|bytes: &[u8]| {
    if let Ok(t) = std::str::from_utf8(bytes) {
        let _ = ratbrdf::output::scene::parse_manifest(t, std::path::Path::new("fuzz.toml"));
    }
});
