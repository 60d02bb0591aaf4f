//! `include/ratbrdf.h` is what cbindgen generates from `src/lib.rs` with
//! `cbindgen.toml`: a C client never compiles against a stale header.
//! Regenerate with `RATBRDF_UPDATE_HEADER=1 cargo test -p ratbrdf-capi --test header`.

use std::path::Path;

#[test]
fn header_is_up_to_date() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(dir.join("cbindgen.toml")).expect("cbindgen.toml");
    let mut generated = vec![];
    cbindgen::Builder::new()
        .with_src(dir.join("src/lib.rs"))
        .with_config(config)
        .generate()
        .expect("cbindgen parses src/lib.rs")
        .write(&mut generated);
    let path = dir.join("include/ratbrdf.h");
    if std::env::var_os("RATBRDF_UPDATE_HEADER").is_some() {
        std::fs::write(&path, &generated).unwrap();
    }
    let committed = std::fs::read(&path).unwrap_or_default();
    assert!(
        committed == generated,
        "{} is out of date: run RATBRDF_UPDATE_HEADER=1 cargo test -p ratbrdf-capi --test header",
        path.display()
    );
}
